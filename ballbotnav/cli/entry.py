"""The ``ballbotnav`` executable: the signal policy first, then the command line.

The policy is installed before typer and the stages are imported, so an
interrupt during start-up also ends with one line and ``128 + signum``.
"""

from __future__ import annotations

import sys

from ballbotnav.cli.signals import interrupt_policy, report_interrupt
from ballbotnav.errors import Interrupted


def main() -> None:
    """Run ``ballbotnav`` with the arguments of this process."""
    with interrupt_policy():
        try:
            from ballbotnav.cli.app import main as run_command_line
        except Interrupted as exc:
            sys.exit(report_interrupt(exc.signum))
        run_command_line(None)
