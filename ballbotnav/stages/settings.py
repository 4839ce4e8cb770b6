"""The whole configuration: one section per part of the pipeline.

``configs/default.yaml`` spells out these built-in defaults; a user's YAML
file overrides any subset of them, and command-line flags override the YAML
(flag > YAML > built-in default). Each stage records the sections it used, as
YAML, in its artifact.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from ballbotnav.config import (
    describe_fields,
    dump_yaml,
    parse_section,
    read_yaml,
    setting,
    setting_info,
    to_plain,
)
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.mujoco_model import MujocoConfig
from ballbotnav.drivers.settings import SerialDriverConfig, SimDriverConfig
from ballbotnav.emulator.settings import EmulatorConfig
from ballbotnav.errors import ConfigError
from ballbotnav.graph.settings import GraphConfig
from ballbotnav.library.settings import InstantiateConfig
from ballbotnav.model.params import BallbotParams
from ballbotnav.planning.settings import PlanConfig
from ballbotnav.policies.settings import PolicyConfig, VerificationConfig
from ballbotnav.primitives.palette import PaletteConfig
from ballbotnav.runtime.settings import ExecutionConfig, SupervisorConfig
from ballbotnav.safe_yaml import YamlProblem, load_yaml
from ballbotnav.stages.scenario import DemoConfig
from ballbotnav.stages.sections import sections_yaml  # noqa: F401  (re-exported: the stages record sections)

DEFAULTS_SOURCE = "<built-in defaults>"


@dataclasses.dataclass(frozen=True)
class Config:
    """Every configurable setting of ballbotnav, by section."""

    model: BallbotParams = setting(BallbotParams(), doc="physical parameters and limits of the robot")
    balancing: BalancingConfig = setting(BalancingConfig(), doc="inner balancing LQR")
    primitives: PaletteConfig = setting(PaletteConfig(), doc="design-primitives: the palette and the planner")
    policies: PolicyConfig = setting(PolicyConfig(), doc="synthesize-policies: tracking laws and domains")
    verification: VerificationConfig = setting(
        VerificationConfig(), doc="verify: samples, perturbations, noise and domain sizing"
    )
    instantiate: InstantiateConfig = setting(InstantiateConfig(), doc="instantiate: the library over a map")
    graph: GraphConfig = setting(GraphConfig(), doc="graph: the gracefully-prepares relation")
    plan: PlanConfig = setting(PlanConfig(), doc="plan: the criterion and the goal")
    supervisor: SupervisorConfig = setting(SupervisorConfig(), doc="the hybrid supervisor")
    execution: ExecutionConfig = setting(ExecutionConfig(), doc="simulate/run: timeouts of a supervised run")
    sim: SimDriverConfig = setting(SimDriverConfig(), doc="the simulated robot driver (simulate, run --driver sim)")
    serial: SerialDriverConfig = setting(SerialDriverConfig(), doc="the serial robot driver (run --driver serial)")
    mujoco: MujocoConfig = setting(
        MujocoConfig(),
        doc="the MuJoCo robot driver (--driver mujoco): its physics; the rest as the sim section says",
    )
    demo: DemoConfig = setting(DemoConfig(), doc="demo: the lab scenario and the paper's three experiments")
    emulator: EmulatorConfig = setting(EmulatorConfig(), doc="robot-emulator: the simulated robot behind a pseudo-terminal")


def load_config(path: str | Path | None) -> Config:
    """Load a YAML config file over the built-in defaults (None: defaults only).

    Raises
    ------
    ConfigError
        If the file is missing or malformed, or a key is unknown, mistyped or out of range.
    """
    if path is None:
        return Config()
    return parse_section(Config, read_yaml(path), source=str(path))


def sections_from_yaml(text: str, source: str) -> Config:
    """Rebuild a :class:`Config` from the YAML recorded in an artifact (other sections default)."""
    try:
        data = load_yaml(text)
    except YamlProblem as exc:
        raise ConfigError(f"{source}: {exc}") from None
    return parse_section(Config, data or {}, source=source)


DEFAULT_YAML_HEADER = """\
# ballbotnav built-in defaults, one section per part of the pipeline.
# A config file may override any subset of these keys; command-line flags
# override the file. Units are in the key names or in docs/configuration.md.
# Regenerate with: python -m ballbotnav.stages.settings > configs/default.yaml
"""


def default_yaml() -> str:
    """The text of ``configs/default.yaml``: every built-in default, commented header first."""
    return DEFAULT_YAML_HEADER + dump_yaml(Config())


FAST_YAML_HEADER = """\
# The fast palette (issue #17): cruises at 1.0 and (diagonally) 1.5 m/s, near-minimum-time moves
# (ballbotnav.primitives.fast_palette). Opt-in: pass it with `-c configs/fast.yaml` to
# design-primitives and every later stage (or `bench --suite arrival --palette fast`).
# Every other key takes its value from configs/default.yaml. The lab demo's surveillance
# goals move at 0.5 m/s, a speed this palette has no trim for: run `demo` on the default palette.
# Regenerate with: python -m ballbotnav.stages.settings --fast > configs/fast.yaml
"""


def fast_config() -> Config:
    """The configuration of ``configs/fast.yaml``: the defaults with the fast palette.

    The trim speed limit is raised to the palette's fastest cruise; nothing
    else differs from the defaults.
    """
    from ballbotnav.primitives.fast_palette import RAPID_SPEED_M_S, fast_palette_config

    defaults = Config()
    return dataclasses.replace(
        defaults,
        model=dataclasses.replace(defaults.model, trim_speed_limit_m_s=RAPID_SPEED_M_S),
        primitives=fast_palette_config(),
    )


def fast_yaml() -> str:
    """The text of ``configs/fast.yaml``: the ``model`` limit and the ``primitives`` section of :func:`fast_config`."""
    config = fast_config()
    return FAST_YAML_HEADER + dump_yaml(
        {"model": {"trim_speed_limit_m_s": config.model.trim_speed_limit_m_s}, "primitives": to_plain(config.primitives)}
    )


def configuration_markdown() -> str:
    """The text of ``docs/configuration.md``: every key with type, unit, default and meaning."""
    lines = [
        "# Configuration reference",
        "",
        "Generated from the code by `python -m ballbotnav.stages.settings --markdown`;",
        "`configs/default.yaml` holds the same defaults as YAML. Precedence: command-line",
        "flag > YAML file > built-in default. Unknown keys, wrong types and out-of-range",
        "values are rejected with the file, the key path and the value.",
        "",
        "Numbers may be written in scientific notation (`1e-09`, read as a float as in",
        "YAML 1.2); dates are not special (`2001-02-03` is a string). Every size,",
        "count, rate, duration and worker setting has an upper bound (column *allowed*),",
        "so that no configuration can make a stage allocate without limit or run for",
        "ever. A YAML file may have at most 4 MiB and expand to at most 1 000 000 nodes",
        "(aliases counted). Scripted forces (`--push`, `--drag`, `demo.drag`) take",
        "components within ±1000 N, starts within a day and durations within an hour.",
        "",
    ]
    for field in dataclasses.fields(Config):
        section = getattr(Config(), field.name)
        lines += [f"## `{field.name}`", "", setting_info(field).doc.capitalize() + ".", ""]
        lines += ["| key | type | unit | default | allowed | meaning |", "|---|---|---|---|---|---|"]
        for key, type_name, unit, default, doc, bounds in describe_fields(type(section)):
            shown = _short_default(default)
            lines.append(f"| `{field.name}.{key}` | {type_name} | {unit or ''} | {shown} | {bounds} | {doc} |")
        lines.append("")
    return "\n".join(lines)


def _short_default(value: object) -> str:
    if isinstance(value, list) and value and isinstance(value[0], dict):
        return f"{len(value)} entries (see configs/default.yaml)"
    text = "null" if value is None else str(value).replace("|", "\\|")
    return f"`{text}`"


if __name__ == "__main__":
    import sys

    if "--markdown" in sys.argv[1:]:
        print(configuration_markdown(), end="")
    elif "--fast" in sys.argv[1:]:
        print(fast_yaml(), end="")
    else:
        print(default_yaml(), end="")
