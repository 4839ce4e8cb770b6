"""The ``ballbotnav`` executable: the signal policy first, then the command line.

The policy is installed before typer and the stages are imported, so an
interrupt during start-up also ends with one line and ``128 + signum``.

Before NumPy is imported, the BLAS libraries are asked for one thread
(:func:`single_threaded_blas`) unless the environment already says how many.
Every matrix here is small (4×4 to 8×8): a BLAS thread pool only adds its
start-up and its spinning threads, which on a 2-core machine compete with the
command itself and with the process pools that do the parallel work (a
worker pool of N processes, each with its own BLAS pool, oversubscribes the
cores).
"""

from __future__ import annotations

import os
import sys
from collections.abc import MutableMapping

from ballbotnav.cli.signals import interrupt_policy, report_interrupt
from ballbotnav.errors import Interrupted

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Thread-count variables of the BLAS builds NumPy and SciPy ship with (OpenBLAS, OpenMP, MKL)."""


def single_threaded_blas(environ: MutableMapping[str, str] = os.environ) -> None:
    """Ask for one BLAS thread through every variable in :data:`BLAS_THREAD_VARIABLES` that is not set.

    A value the user set is kept. Must run before NumPy is imported: the
    libraries read the variables once, when they load. Child processes
    (worker pools) inherit them.
    """
    for name in BLAS_THREAD_VARIABLES:
        environ.setdefault(name, "1")


def main() -> None:
    """Run ``ballbotnav`` with the arguments of this process."""
    single_threaded_blas()
    with interrupt_policy():
        try:
            from ballbotnav.cli.app import main as run_command_line
        except Interrupted as exc:
            sys.exit(report_interrupt(exc.signum))
        run_command_line(None)
