"""The main job: the whole pipeline on the lab map, then the paper's three experiments.

Every artifact goes to one folder. A stage is skipped when its artifact is
still current — same kind, same recorded config, made from the very input
files that are there now, by this version — so a second run only re-runs the
experiments and redraws the figures.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from ballbotnav import __version__
from ballbotnav.artifacts import Artifact, file_sha256, open_artifact
from ballbotnav.artifacts.library_io import load_graph, load_library
from ballbotnav.artifacts.policies_io import load_policies
from ballbotnav.artifacts.primitives_io import load_primitives
from ballbotnav.artifacts.store import text_sha256
from ballbotnav.errors import ArtifactError
from ballbotnav.graph.policy_graph import PolicyGraph
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import PlanTree
from ballbotnav.resources import bundled_path
from ballbotnav.runtime.execution import RunResult
from ballbotnav.runtime.surveillance import run_surveillance
from ballbotnav.stages import design_primitives, execute, synthesize_policies, verify
from ballbotnav.stages import library as library_stage
from ballbotnav.stages import plan as plan_stage
from ballbotnav.stages.settings import Config, sections_yaml
from ballbotnav.types import ProgressCallback

T = TypeVar("T")
TASK = "demo"

DEMO_ANIMATION_FPS = 10.0
"""Frames per second of the demo's drag animation (keeps the figures step short)."""

DRAG_VIEW_MARGIN_M = 0.6
"""The drag figure shows the run's path and goal with this margin (m), not the whole map."""


@dataclasses.dataclass(frozen=True)
class StepReport:
    """One step of the demo: what it made, how long it took, whether it was reused."""

    name: str
    output: Path
    seconds: float
    reused: bool
    detail: str


@dataclasses.dataclass(frozen=True)
class DemoReport:
    """Everything the demo did, for the summary table."""

    steps: tuple[StepReport, ...]
    figures: tuple[Path, ...]
    facts: dict[str, Any]

    @property
    def seconds(self) -> float:
        """Wall time of all steps (s)."""
        return sum(step.seconds for step in self.steps)


def map_path(name: str) -> Path:
    """A bundled map by name (``lab.yaml``), or any path to a map file."""
    path = Path(name)
    return path if path.exists() else bundled_path("maps", name)


def _current(
    path: Path, kind: str, config_yaml: str, upstream: list[Path], same_input: Callable[[Artifact], bool] | None = None
) -> bool:
    """Whether ``path`` is an artifact that re-running its stage would make again.

    ``same_input``: a further test of an input that is not an artifact (the map of a library).
    """
    if not path.exists():
        return False
    try:
        with open_artifact(path, kind) as artifact:
            provenance = artifact.provenance
            if same_input is not None and not same_input(artifact):
                return False
    except ArtifactError:
        return False
    recorded = sorted(record.sha256 for record in provenance.inputs)
    return (
        provenance.ballbotnav_version == __version__
        and provenance.config_sha256 == text_sha256(config_yaml)
        and recorded == sorted(file_sha256(p) for p in upstream)
    )


class _Steps:
    """Runs the demo's steps, timing them and skipping current artifacts."""

    def __init__(self, out: Path, progress: ProgressCallback, total: int) -> None:
        self.out = out
        self.progress = progress
        self.total = total
        self.reports: list[StepReport] = []

    def stage(
        self,
        name: str,
        kind: str,
        config_yaml: str,
        upstream: list[Path],
        make: Callable[[Path], str],
        same_input: Callable[[Artifact], bool] | None = None,
    ) -> Path:
        path = self.out / f"{name}.h5"
        started = time.perf_counter()
        reused = _current(path, kind, config_yaml, upstream, same_input)
        detail = "reused (provenance current)" if reused else make(path)
        self._done(name, path, time.perf_counter() - started, reused, detail)
        return path

    def step(self, name: str, output: Path, work: Callable[[], str]) -> None:
        started = time.perf_counter()
        detail = work()
        self._done(name, output, time.perf_counter() - started, False, detail)

    def _done(self, name: str, path: Path, seconds: float, reused: bool, detail: str) -> None:
        self.reports.append(StepReport(name, path, seconds, reused, detail))
        self.progress(TASK, len(self.reports), self.total)


def run_demo(config: Config, out: Path, progress: ProgressCallback | None = None) -> DemoReport:
    """The pipeline on the lab map, the three experiments, and their figures, all written to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    demo = config.demo
    steps = _Steps(out, progress or (lambda task, done, total: None), total=13)
    facts: dict[str, Any] = {}
    primitives_path, verified_path = _design(steps, config)
    lab = _Site.made(steps, config, verified_path, map_path(demo.map), "library", "graph")
    tree_path = out / "tree.h5"
    tree = _plan(steps, config, lab, tree_path, facts)
    runs = _point_point(steps, config, lab, tree_path, tree)
    runs["drag"] = _drag(steps, config, lab, tree_path, tree)
    loop = _Site.made(steps, config, verified_path, map_path(demo.surveillance_map), "library_loop", "graph_loop")
    runs["surveillance"] = _surveillance(steps, config, loop, facts)
    figures = _figures(steps, config, out, primitives_path, verified_path, lab.library, lab.occupancy, lab.graph, tree,
                       runs, loop.library, loop.occupancy)
    facts.update(
        palette=len(lab.library.palette), instances=len(lab.library), edges=lab.graph.edges,
        coverage=lab.library.coverage, outcomes={name: run.outcome for name, run in runs.items()},
        handover_jump_deg=max((float(np.degrees(r.jumps_at("handover")).max(initial=0.0)) for k, r in runs.items()
                               if k.startswith("point_point")), default=0.0),
    )
    return DemoReport(steps=tuple(steps.reports), figures=tuple(figures), facts=facts)


def _design(steps: _Steps, config: Config) -> tuple[Path, Path]:
    """The primitives, policies and verified steps; returns the primitives' and the verified policies' paths."""
    primitives_path = steps.stage(
        "primitives", "primitives", sections_yaml(config, *design_primitives.SECTIONS), [],
        lambda path: design_primitives.write(config, path).summary.headline,
    )
    policies_path = steps.stage(
        "policies", "policies", sections_yaml(config, *synthesize_policies.SECTIONS), [primitives_path],
        lambda path: synthesize_policies.write(primitives_path, config, path).summary.headline,
    )
    verified_path = steps.stage(
        "verified", "verified", sections_yaml(config, *verify.SECTIONS), [policies_path],
        lambda path: verify.write(policies_path, config, path).summary.headline,
    )
    return primitives_path, verified_path


@dataclasses.dataclass(frozen=True)
class _Site:
    """A map with its library and graph, made (or reused) by the library and graph steps."""

    graph_path: Path
    library: Library
    occupancy: OccupancyMap
    graph: PolicyGraph

    @classmethod
    def made(cls, steps: _Steps, config: Config, verified_path: Path, map_file: Path, library_name: str,
             graph_name: str) -> _Site:
        occupancy = library_stage.read_map(map_file)
        library_path = steps.stage(
            library_name, "library", sections_yaml(config, *library_stage.INSTANTIATE_SECTIONS), [verified_path],
            lambda path: library_stage.write_library(verified_path, map_file, config, path, occupancy=occupancy)
            .summary.headline,
            same_input=lambda artifact: artifact.attr("/", "map_sha256") == occupancy.sha256,
        )
        graph_path = steps.stage(
            graph_name, "graph", sections_yaml(config, *library_stage.GRAPH_SECTIONS), [library_path],
            lambda path: library_stage.write_graph(library_path, config, path).summary.headline,
        )
        library, occupancy, _ = load_library(library_path)
        graph, _ = load_graph(graph_path)
        return cls(graph_path=graph_path, library=library, occupancy=occupancy, graph=graph)


def _plan(steps: _Steps, config: Config, lab: _Site, tree_path: Path, facts: dict[str, Any]) -> PlanTree:
    """The plan step (always run: it takes milliseconds); records the planning time and the reach."""
    goal = np.array([*config.demo.goal, 0.0, 0.0])
    planned: list[PlanTree] = []

    def plan() -> str:
        outcome = plan_stage.write_tree(lab.graph_path, config, goal, tree_path)
        planned.append(outcome.value.tree)
        facts["plan_ms"] = 1e3 * outcome.value.seconds
        return outcome.summary.headline

    steps.step("plan", tree_path, plan)
    facts["reach"] = _recorded_reach(tree_path)
    return planned[0]


def _point_point(steps: _Steps, config: Config, lab: _Site, tree_path: Path, tree: PlanTree) -> dict[str, RunResult]:
    """The paper's point-point experiment: one run from each demo start to the goal."""
    starts = config.demo.starts
    runs: dict[str, RunResult] = {}

    def point_point() -> str:
        for index, start in enumerate(starts):
            driver = execute.sim_driver(config, np.array([*start.xy, 0.0, 0.0]))
            runs[f"point_point_{index + 1}"] = execute.logged_run(
                steps.out / f"point_point_{index + 1}.h5", config, tree_path, driver,
                lambda tick, d=driver: execute.supervise(config, lab.library, tree, d, occupancy=lab.occupancy,
                                                         on_tick=tick),
            )
        reached = sum(r.success for r in runs.values())
        return f"{reached} of {len(starts)} runs reached the goal"

    steps.step("point-point", steps.out / "point_point_1.h5", point_point)
    return runs


def _drag(steps: _Steps, config: Config, lab: _Site, tree_path: Path, tree: PlanTree) -> RunResult:
    """The paper's drag experiment: a run pulled off its route on the way and recovering."""
    demo = config.demo
    runs: list[RunResult] = []

    def drag() -> str:
        driver = execute.sim_driver(config, np.array([*demo.drag_start.xy, 0.0, 0.0]), [demo.drag])
        runs.append(result := execute.logged_run(
            steps.out / "drag.h5", config, tree_path, driver,
            lambda tick: execute.supervise(config, lab.library, tree, driver, occupancy=lab.occupancy, on_tick=tick),
        ))
        return f"{result.outcome}; {result.events.count('domain_exit')} domain exits, {result.events.count('switch')} switches"

    steps.step("drag", steps.out / "drag.h5", drag)
    return runs[0]


def _surveillance(steps: _Steps, config: Config, loop: _Site, facts: dict[str, Any]) -> RunResult:
    """The paper's surveillance experiment: loops through moving goal states, replanning at each."""
    demo = config.demo
    planner = plan_stage.planner(config, loop.library, loop.graph, loop.occupancy)
    runs: list[RunResult] = []

    def surveillance() -> str:
        driver = execute.sim_driver(config, np.array([*demo.surveillance_start.xy, 0.0, 0.0]))
        runs.append(result := execute.logged_run(
            steps.out / "surveillance.h5", config, loop.graph_path, driver,
            lambda tick: run_surveillance(driver, planner, demo.surveillance, config.supervisor, config.execution,
                                          approach=execute.approach_for(config, loop.library, loop.occupancy),
                                          on_tick=tick),
        ))
        facts["replan_ms_median"] = 1e3 * float(np.median(result.replan_wall_s)) if result.replan_wall_s.size else 0.0
        return (f"{result.outcome}; {result.goals_reached} of {demo.surveillance.visits} goals, "
                f"replanning {facts['replan_ms_median']:.2f} ms median")

    steps.step("surveillance", steps.out / "surveillance.h5", surveillance)
    return runs[0]


def _recorded_reach(tree_path: Path) -> dict[str, float]:
    """The reach fractions stored in a tree artifact (empty for a tree planned without a map)."""
    with open_artifact(tree_path, "tree") as artifact:
        attrs = artifact.attrs("/")
    return {key[len("reach_"):]: float(value) for key, value in attrs.items() if key.startswith("reach_")}


def _figures(steps: _Steps, config: Config, out: Path, primitives_path: Path, verified_path: Path, library,  # type: ignore[no-untyped-def]
             occupancy, graph, tree, runs: dict[str, RunResult], loop_library, loop_occupancy) -> list[Path]:
    from ballbotnav import plotting

    written: list[Path] = []

    def draw() -> str:
        primitives, _ = load_primitives(primitives_path)
        policies, _ = load_policies(verified_path, kinds=("verified",))
        point_point = [run for name, run in runs.items() if name.startswith("point_point")]
        starts = np.array([[*p.xy, 0.0, 0.0] for p in config.demo.starts])
        demo = config.demo
        loop = demo.surveillance
        first = point_point[0]
        figures = {
            "primitives.png": plotting.plot_primitives(primitives),
            "primitive_families.png": plotting.plot_primitive_families(primitives),
            "policy_domains.png": plotting.plot_policy_domains(policies[_showcase(policies.names)]),
            "library.png": plotting.plot_library(library, occupancy),
            "graph.png": plotting.plot_graph(graph, library, occupancy),
            "tree.png": plotting.plot_tree(tree, library, occupancy, start_states=starts),
            "point_point.png": plotting.plot_run(point_point, library, occupancy, tree=tree),
            "point_point_angles.png": plotting.plot_body_angles(first, params=config.model),
            "drag.png": plotting.plot_run(runs["drag"], library, occupancy, tree=tree, forces=[demo.drag],
                                          view_margin_m=DRAG_VIEW_MARGIN_M),
            "drag_angles.png": plotting.plot_body_angles(runs["drag"], forces=[demo.drag], params=config.model),
            "surveillance.png": plotting.plot_run(runs["surveillance"], loop_library, loop_occupancy, domains=False,
                                                  goal_states=loop.goal_states, loop_goals=len(loop.goals)),
            "surveillance_angles.png": plotting.plot_body_angles(runs["surveillance"], params=config.model),
        }
        for name, figure in figures.items():
            written.append(plotting.save_figure(figure, out / name))
        if config.demo.animation:
            animation = plotting.animate_run(runs["drag"], library, occupancy, fps=DEMO_ANIMATION_FPS,
                                             params=config.model)
            written.append(plotting.save_animation(animation, out / "drag.gif"))
        return f"{len(written)} figures"

    steps.step("figures", out, draw)
    return written


def _showcase(names: tuple[str, ...]) -> str:
    for name in ("turn_left_fast", "move_knight_x", "move_x1"):
        if name in names:
            return name
    return names[-1]
