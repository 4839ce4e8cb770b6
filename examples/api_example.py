"""Use ballbotnav as a library: design, synthesize, verify, tile, plan and run in memory.

Run from the repository root: ``python examples/api_example.py``. Each stage
is a plain function with in-memory objects in and out; nothing is written.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ballbotnav.drivers.sim import SimDriver
from ballbotnav.navigation.execution import execute
from ballbotnav.navigation.graph import build_graph
from ballbotnav.navigation.library import instantiate
from ballbotnav.navigation.maps import load_map
from ballbotnav.navigation.planning import Planner
from ballbotnav.navigation.supervisor import Supervisor
from ballbotnav.policies.synthesis import synthesize_policies
from ballbotnav.policies.verification import verify_policies
from ballbotnav.primitives.design import design_palette
from ballbotnav.resources import bundled_path
from ballbotnav.stages.settings import Config


def main() -> None:
    config = Config()  # the built-in defaults of configs/default.yaml
    verification = dataclasses.replace(config.verification, surface_samples=24, interior_samples=8)

    primitives = design_palette(config.primitives, config.model)
    policies = synthesize_policies(primitives, config.policies, config.model, config.balancing)
    verified = verify_policies(policies, verification, config.model, config.balancing)
    print(f"{len(primitives)} primitives, verified at trim-domain scale {verified.scale_m:.3f} m")

    lab = load_map(bundled_path("maps", "lab.yaml"))
    library = instantiate(verified.policies, lab, config.instantiate, config.model)
    graph = build_graph(library, config.graph)
    planner = Planner(library, graph, occupancy=lab)
    tree = planner.tree([2.0, 2.0])
    print(f"library {len(library)} instances, {graph.edges} edges; {int(tree.reachable.sum())} nodes reach (2, 2)")

    start = np.zeros(8)
    start[:2] = (0.5, 0.5)
    sim = dataclasses.replace(config.sim, plant=dataclasses.replace(config.sim.plant, initial_state=tuple(start)))
    with SimDriver(config.model, config.balancing, sim) as robot:
        result = execute(robot, Supervisor(library, tree, config.supervisor), config=config.execution)
    lean = np.degrees(np.hypot(result.state[:, 4], result.state[:, 5])).max()
    print(f"{result.outcome} after {result.duration_s:.1f} s, peak lean {lean:.2f} deg")


if __name__ == "__main__":
    main()
