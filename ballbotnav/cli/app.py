"""The ``ballbotnav`` command line: a root callback and one command per stage.

This is the only module tree that imports typer. Commands are thin: they parse
options, load the configuration, call a stage function and print a summary.
:func:`main` turns every :class:`~ballbotnav.errors.BallbotnavError` into exit
code 2 and a single line on stderr (the traceback too with ``--verbose``).
"""

from __future__ import annotations

import signal
import sys
import threading
import traceback
from typing import Annotated

import typer

from ballbotnav import __version__
from ballbotnav.errors import BallbotnavError

app = typer.Typer(
    name="ballbotnav",
    help="Graceful navigation for balancing mobile robots by sequential composition "
    "of verified motion policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"ballbotnav {__version__}")
        raise typer.Exit()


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
    from ballbotnav.cli import commands

    commands.register(app)


def _wants_verbose(args: list[str]) -> bool:
    for arg in args:
        if arg in ("--verbose", "-v"):
            return True
        if not arg.startswith("-"):
            return False
    return False


def _one_line(message: str) -> str:
    return " ".join(str(message).split())


def main(argv: list[str] | None = None) -> None:
    """Run the command line and exit with its status code.

    Exit codes: 0 success, 1 a ``check`` found problems, 2 bad user input
    (config, artifact, map, goal, usage), 130 interrupted.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    verbose = _wants_verbose(args)
    _register_commands()
    interrupted = threading.Event()

    def on_interrupt(signum: int, frame: object) -> None:
        # Native code (CasADi) may turn the KeyboardInterrupt into another error; the flag remembers why.
        interrupted.set()
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_interrupt) if _main_thread() else None
    try:
        code = app(args=args, prog_name="ballbotnav", standalone_mode=False)
    except BallbotnavError as exc:
        if verbose:
            traceback.print_exc()
        typer.echo(f"ballbotnav: error: {_one_line(str(exc))}", err=True)
        code = EXIT_USER_ERROR
    except typer.Abort:
        typer.echo("ballbotnav: interrupted", err=True)
        code = EXIT_INTERRUPTED
    except KeyboardInterrupt:
        typer.echo("ballbotnav: interrupted", err=True)
        code = EXIT_INTERRUPTED
    except Exception as exc:  # click usage errors and the like
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            code = exc.exit_code
        elif interrupted.is_set():
            typer.echo("ballbotnav: interrupted", err=True)
            code = EXIT_INTERRUPTED
        else:
            raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    sys.exit(code if isinstance(code, int) else 0)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()
