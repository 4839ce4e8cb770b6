"""The executable asks the BLAS libraries for one thread unless the user said otherwise."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from ballbotnav.cli.entry import BLAS_THREAD_VARIABLES, single_threaded_blas


def test_unset_variables_are_set_to_one_thread() -> None:
    environ: dict[str, str] = {}
    single_threaded_blas(environ)
    assert environ == dict.fromkeys(BLAS_THREAD_VARIABLES, "1")


def test_a_value_the_user_set_is_kept() -> None:
    environ = {"OPENBLAS_NUM_THREADS": "4", "PATH": "/bin"}
    single_threaded_blas(environ)
    assert environ["OPENBLAS_NUM_THREADS"] == "4"
    assert environ["PATH"] == "/bin"
    assert all(environ[name] == "1" for name in BLAS_THREAD_VARIABLES if name != "OPENBLAS_NUM_THREADS")


CHILD = """
import json, os, sys
import ballbotnav.cli.entry as entry
numpy_before_main = "numpy" in sys.modules
import ballbotnav.cli.app as app
seen = {}
def command_line(args):
    seen.update({name: os.environ.get(name) for name in entry.BLAS_THREAD_VARIABLES})
app.main = command_line
entry.main()
print(json.dumps({"numpy_before_main": numpy_before_main, "seen": seen}))
"""


def test_main_sets_them_before_the_command_line_and_before_numpy_loads() -> None:
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREAD_VARIABLES}
    env["OMP_NUM_THREADS"] = "3"
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, timeout=120, check=True)
    report = json.loads(out.stdout.strip().splitlines()[-1])
    assert report["numpy_before_main"] is False
    assert report["seen"] == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "3", "MKL_NUM_THREADS": "1"}
