"""The ``ballbotnav`` command line: a root callback and one command per stage.

This is the only module tree that imports typer. Commands are thin: they parse
options, load the configuration, call a stage function and print a summary.
:func:`main` turns every :class:`~ballbotnav.errors.BallbotnavError` into exit
code 2 and a single line on stderr (the traceback too with ``--verbose``).
"""

from __future__ import annotations

import signal
import sys
import traceback
from typing import Annotated

import typer

from ballbotnav.cli.signals import InterruptFlag, interrupt_policy, report_interrupt
from ballbotnav.errors import BallbotnavError, Interrupted

app = typer.Typer(
    name="ballbotnav",
    help="Graceful navigation for balancing mobile robots by sequential composition "
    "of verified motion policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: rendering it with rich costs 0.2 s of start-up
)

EXIT_USER_ERROR = 2


def _print_version(value: bool) -> None:
    if value:
        typer.echo(_version_line())
        raise typer.Exit()


def _version_line() -> str:
    from ballbotnav import __version__

    return f"ballbotnav {__version__}"


def _wants_version(args: list[str]) -> bool:
    """Whether ``--version`` is among the root options (before the command name)."""
    for arg in _options_part(args):
        if arg == "--version":
            return True
        if not arg.startswith("-"):
            return False
    return False


@app.callback()
def root(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_print_version, is_eager=True, help="Print the version and exit."),
    ] = False,
    verbose: Annotated[
        bool, typer.Option("--verbose", "-v", help="Show tracebacks and more detail on errors.")
    ] = False,
) -> None:
    """Plan and control graceful motion for a ballbot: design → verify → tile → plan → run."""


def _register_commands() -> None:
    """Attach the subcommands to ``app``, once per process.

    :func:`main` can run many times in one process (the tests call it
    in-process): registering again would append another copy of every command,
    and typer rebuilds the click group from all of them on each call.
    """
    if app.registered_commands:
        return
    from ballbotnav.cli import commands

    commands.register(app)


def _wants_verbose(args: list[str]) -> bool:
    return any(arg in _VERBOSE_FLAGS for arg in _options_part(args))


_VERBOSE_FLAGS = ("--verbose", "-v")


def _options_part(args: list[str]) -> list[str]:
    """The arguments before a ``--`` (after it everything is a value)."""
    return args[: args.index("--")] if "--" in args else args


def _verbose_first(args: list[str]) -> list[str]:
    """Move ``-v/--verbose`` to the root, wherever it was typed (``ballbotnav plan -v ...``)."""
    options = _options_part(args)
    if not any(arg in _VERBOSE_FLAGS for arg in options):
        return args
    rest = [arg for arg in options if arg not in _VERBOSE_FLAGS] + args[len(options) :]
    return ["--verbose", *rest]


def _one_line(message: str) -> str:
    return " ".join(str(message).split())


def _click_exception_type() -> type[Exception]:
    """The ClickException class of the click that typer uses (typer >= 0.29 bundles its own)."""
    for cls in typer.BadParameter.__mro__:
        if cls.__name__ == "ClickException":
            return cls
    return typer.BadParameter  # pragma: no cover - every click has the base class


def _usage_line(exc: Exception) -> str:
    """One line for a usage error: what was wrong, and where to find help."""
    context = getattr(exc, "ctx", None)
    command = getattr(context, "command_path", None) or "ballbotnav"
    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    return f"ballbotnav: error: {_one_line(message)} (see '{command} --help')"


def main(argv: list[str] | None = None) -> None:
    """Run the command line and exit with its status code.

    Exit codes: 0 success (for ``simulate`` and ``run``: every goal reached),
    1 a ``check`` found problems, 2 bad user input (config, artifact, map, goal,
    usage, an artifact output not named ``*.h5``/``*.hdf5``), 3 a ``simulate`` or
    ``run`` that ended without reaching its goal (any outcome but
    ``reached_goal``: balancing, stopped, timeout, fell; the run log is still
    written), 128 + the signal number when interrupted (130 SIGINT, 143 SIGTERM,
    129 SIGHUP). ``campaign`` exits 0 and reports its runs' outcomes.
    """
    with interrupt_policy() as interrupted:
        try:
            args = _verbose_first(list(sys.argv[1:] if argv is None else argv))
            verbose = _wants_verbose(args)
            if not args:
                _print_root_help()  # like click's no_args_is_help: the help, and the usage-error code
                sys.exit(EXIT_USER_ERROR)
            if _wants_version(args):  # eager, as the root option is: no command needs to be built
                typer.echo(_version_line())
                sys.exit(0)
            _register_commands()
            code = _run(args, verbose, interrupted)
        except Interrupted as exc:
            code = report_interrupt(exc.signum)
    sys.exit(code)


def _run(args: list[str], verbose: bool, interrupted: InterruptFlag) -> int:
    click_exception = _click_exception_type()
    try:
        code = app(args=args, prog_name="ballbotnav", standalone_mode=False)
    except BallbotnavError as exc:
        if verbose:
            traceback.print_exc()
        typer.echo(f"ballbotnav: error: {_one_line(str(exc))}", err=True)
        return EXIT_USER_ERROR
    except Interrupted as exc:
        if verbose:
            traceback.print_exc()
        return report_interrupt(exc.signum)
    except (typer.Abort, KeyboardInterrupt):
        return report_interrupt(interrupted.signum or signal.SIGINT)
    except Exception as exc:
        if isinstance(exc, click_exception):
            if verbose:
                traceback.print_exc()
            typer.echo(_usage_line(exc), err=True)
            return EXIT_USER_ERROR
        if interrupted.signum is not None:  # native code turned the interrupt into another error
            return report_interrupt(interrupted.signum)
        raise
    if interrupted.signum is not None:
        return report_interrupt(interrupted.signum)
    return code if isinstance(code, int) else 0


def _print_root_help() -> None:
    _register_commands()
    app(args=["--help"], prog_name="ballbotnav", standalone_mode=False)


