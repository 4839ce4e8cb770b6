"""Reading YAML from files a user hands over: bounded, typed as people write it, one-line errors.

:func:`load_yaml` is what every YAML reader of ballbotnav (config, task and
map files) uses instead of ``yaml.safe_load``:

* the text and the document it expands to are bounded (:data:`MAX_YAML_BYTES`,
  :data:`MAX_YAML_NODES` counting every alias expansion), so an alias bomb
  ("billion laughs") fails at once, in little memory;
* numbers in scientific notation without a dot (``1e-09``), which YAML 1.1
  reads as strings, are floats, as in YAML 1.2 and in every other reader;
* dates are not special: ``2001-02-30`` is the string it looks like, which the
  setting that receives it can refuse by name;
* whatever goes wrong (syntax, a bad ``!!float abc`` tag, nesting too deep)
  is a :class:`YamlProblem` with one short line saying what and where.

:func:`short_repr` shows a value in error messages without ever rendering
the whole of it.
"""

from __future__ import annotations

import re
import reprlib
from typing import Any

import yaml

MAX_YAML_BYTES = 4 * 1024 * 1024
"""Largest YAML file read (bytes); configs, tasks and maps are a few kB."""

MAX_YAML_NODES = 1_000_000
"""Most nodes a YAML document may expand to, every alias expansion counted."""

MAX_SHOWN_CHARS = 60
"""Longest rendering of a value in an error message."""

_FLOAT_WITHOUT_DOT = re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")
_FLOAT_TAG = "tag:yaml.org,2002:float"
_TIMESTAMP_TAG = "tag:yaml.org,2002:timestamp"
_CONSTRUCTOR_ERRORS = (ValueError, TypeError, OverflowError, KeyError, AttributeError)


class YamlProblem(ValueError):
    """A YAML text cannot be read; the message is one short line (no file name)."""


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats and without timestamps."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, pattern) for tag, pattern in resolvers if tag != _TIMESTAMP_TAG]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(_FLOAT_TAG, _FLOAT_WITHOUT_DOT, list("-+0123456789"))


def load_yaml(text: str) -> Any:
    """Parse one YAML document safely (see the module docstring).

    Parameters
    ----------
    text
        The document.

    Returns
    -------
    Any
        Plain Python data (dicts, lists, str, int, float, bool, None).

    Raises
    ------
    YamlProblem
        On a syntax error, a bad tag, too deep nesting, or a document too large.
    """
    if len(text) > MAX_YAML_BYTES:
        raise YamlProblem(f"YAML text of {len(text)} characters exceeds the {MAX_YAML_BYTES} limit")
    try:
        loader = _Loader(text)  # the reader checks the characters at once
    except yaml.YAMLError as exc:
        raise YamlProblem(describe_yaml_error(exc)) from None
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_size(node)
        return loader.construct_document(node)
    except YamlProblem:
        raise
    except yaml.YAMLError as exc:
        raise YamlProblem(describe_yaml_error(exc)) from None
    except RecursionError:
        raise YamlProblem("malformed YAML: nested too deeply") from None
    except _CONSTRUCTOR_ERRORS as exc:
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise YamlProblem(f"malformed YAML: {reason}") from None
    finally:
        loader.dispose()


def _check_size(root: yaml.Node) -> None:
    """Refuse a document that expands to more than :data:`MAX_YAML_NODES` nodes (aliases counted)."""
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in sizes:
            continue
        children = _children(node)
        if children_done or not children:
            sizes[id(node)] = 1 + sum(sizes[id(child)] for child in children)
            if sizes[id(node)] > MAX_YAML_NODES:
                raise YamlProblem(
                    f"YAML document expands to more than {MAX_YAML_NODES} nodes (aliases counted); refusing it"
                )
            continue
        stack.append((node, True))
        stack.extend((child, False) for child in children if id(child) not in sizes)


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [item for pair in node.value for item in pair]
    return []


def describe_yaml_error(exc: yaml.YAMLError) -> str:
    """One line on a YAML syntax error: ``malformed YAML at line L, column C: problem``."""
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    problem = getattr(exc, "problem", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
    return f"malformed YAML{where}: {' '.join(str(problem).split())[:200]}"


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxstring = MAX_SHOWN_CHARS
_REPR.maxother = MAX_SHOWN_CHARS
_REPR.maxlong = MAX_SHOWN_CHARS


def short_repr(value: Any) -> str:
    """``repr(value)`` for an error message, at most :data:`MAX_SHOWN_CHARS` characters.

    Containers are shown a few items deep and wide only, so this takes
    bounded time and memory whatever ``value`` is (even a shared-reference
    structure of astronomical expanded size).
    """
    text = _REPR.repr(value)
    return text if len(text) <= MAX_SHOWN_CHARS else text[: MAX_SHOWN_CHARS - 3] + "..."
