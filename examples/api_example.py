"""Use ballbotnav from Python: the same stage functions the command line and the demo call.

Run from the repository root: ``python examples/api_example.py [FOLDER]``. Each
``write`` function loads its input artifact, runs the stage, saves the result
with its provenance and returns a :class:`~ballbotnav.stages.pipeline.StageOutcome`
holding the object it made (``.value``) and its summary (``.summary``). The
artifacts are the ones ``ballbotnav design-primitives … plan`` would write, so
``ballbotnav check FOLDER/tree.h5`` audits them and ``ballbotnav plot`` draws them.

Verification here uses few samples, to finish in minutes; its failure bound
is correspondingly loose (the summary says how loose).
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

from ballbotnav.resources import bundled_path
from ballbotnav.stages import design_primitives, execute, synthesize_policies, verify
from ballbotnav.stages import library as library_stage
from ballbotnav.stages import plan as plan_stage
from ballbotnav.stages.settings import Config

QUICK_SURFACE_SAMPLES = 24
"""Surface samples per policy and orientation (the default config uses many more)."""
QUICK_INTERIOR_SAMPLES = 8
"""Interior samples per policy and orientation."""


def quick_config() -> Config:
    """The built-in defaults (configs/default.yaml) with a short verification."""
    config = Config()
    verification = dataclasses.replace(
        config.verification, surface_samples=QUICK_SURFACE_SAMPLES, interior_samples=QUICK_INTERIOR_SAMPLES
    )
    return dataclasses.replace(config, verification=verification)


def main(folder: Path, config: Config | None = None) -> str:
    """The pipeline on the bundled lab map into ``folder``, then one simulated run; returns its outcome."""
    config = quick_config() if config is None else config
    primitives = design_primitives.write(config, folder / "primitives.h5")
    policies = synthesize_policies.write(primitives.output, config, folder / "policies.h5")
    verified = verify.write(policies.output, config, folder / "verified.h5")
    lab = bundled_path("maps", "lab.yaml")
    occupancy = library_stage.read_map(lab)
    library = library_stage.write_library(verified.output, lab, config, folder / "library.h5", occupancy=occupancy)
    graph = library_stage.write_graph(library.output, config, folder / "graph.h5")
    tree = plan_stage.write_tree(graph.output, config, np.array([2.0, 2.0, 0.0, 0.0]), folder / "tree.h5")
    for outcome in (primitives, policies, verified, library, graph, tree):
        print(f"{outcome.output.name:16} {outcome.summary.headline}")

    driver = execute.sim_driver(config, np.array([0.5, 0.5, 0.0, 0.0]))
    run = execute.logged_run(
        folder / "run.h5",
        config,
        tree.output,
        driver,
        lambda on_tick: execute.supervise(config, library.value, tree.value.tree, driver, occupancy=occupancy, on_tick=on_tick),
    )
    lean = np.degrees(np.hypot(run.state[:, 4], run.state[:, 5])).max()
    print(f"{run.outcome} after {run.duration_s:.1f} s, peak lean {lean:.2f}° -> {folder / 'run.h5'}")
    return run.outcome


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as temporary:
            main(Path(temporary))
