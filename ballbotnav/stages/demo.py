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
from ballbotnav.artifacts import file_sha256, input_record, open_artifact
from ballbotnav.artifacts.library_io import load_graph, load_library, save_graph, save_library
from ballbotnav.artifacts.policies_io import load_policies, load_verified, save_policies
from ballbotnav.artifacts.primitives_io import load_primitives, save_primitives
from ballbotnav.artifacts.run_io import RunLogWriter
from ballbotnav.artifacts.store import text_sha256
from ballbotnav.artifacts.tree_io import save_tree
from ballbotnav.errors import ArtifactError
from ballbotnav.navigation.execution import RunResult, TickRecord
from ballbotnav.navigation.surveillance import run_surveillance
from ballbotnav.resources import bundled_path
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


def _current(path: Path, kind: str, config_yaml: str, upstream: list[Path]) -> bool:
    """Whether ``path`` is an artifact that re-running its stage would make again."""
    if not path.exists():
        return False
    try:
        with open_artifact(path, kind) as artifact:
            provenance = artifact.provenance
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
    ) -> Path:
        path = self.out / f"{name}.h5"
        started = time.perf_counter()
        reused = _current(path, kind, config_yaml, upstream)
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

    def design(path: Path) -> str:
        primitives = design_primitives.run(config)
        save_primitives(path, primitives, config_yaml=sections_yaml(config, *design_primitives.SECTIONS))
        return f"{len(primitives)} primitives"

    primitives_path = steps.stage(
        "primitives", "primitives", sections_yaml(config, *design_primitives.SECTIONS), [], design
    )

    def synthesize(path: Path) -> str:
        primitives, source = load_primitives(primitives_path)
        policies = synthesize_policies.run(config, primitives)
        save_policies(path, policies, config_yaml=sections_yaml(config, *synthesize_policies.SECTIONS),
                      inputs=[input_record(source, relative_to=out)])
        return f"{len(policies)} policies"

    policies_path = steps.stage(
        "policies", "policies", sections_yaml(config, *synthesize_policies.SECTIONS), [primitives_path], synthesize
    )

    def verification(path: Path) -> str:
        policies, source = load_policies(policies_path, kinds=("policies",))
        result = verify.run(config, policies)
        save_policies(path, result.policies, config_yaml=sections_yaml(config, *verify.SECTIONS),
                      inputs=[input_record(source, relative_to=out)], verification=result)
        return f"scale {result.scale_m:.3f} m, {sum(r.sample_count for r in result.reports)} samples"

    verified_path = steps.stage("verified", "verified", sections_yaml(config, *verify.SECTIONS), [policies_path],
                                verification)
    lab = library_stage.read_map(map_path(demo.map))
    library_path, graph_path = _library(steps, config, verified_path, lab, "library", "graph")
    library, occupancy, library_artifact = load_library(library_path)
    graph, graph_artifact = load_graph(graph_path)
    planner = plan_stage.planner(config, library, graph, occupancy)
    goal = np.array([*demo.goal, 0.0, 0.0])
    tree_path = out / "tree.h5"
    holder: dict[str, Any] = {}

    def plan() -> str:
        started = time.perf_counter()
        holder["tree"] = tree = plan_stage.run(planner, goal)
        facts["plan_ms"] = 1e3 * (time.perf_counter() - started)
        reach = plan_stage.reach(config, planner, tree)
        save_tree(tree_path, tree, config_yaml=sections_yaml(config, *plan_stage.SECTIONS),
                  inputs=[input_record(graph_artifact, relative_to=out)], seconds=facts["plan_ms"] / 1e3,
                  reach=None if reach is None else reach.as_dict())
        return f"{int(tree.reachable.sum())} of {tree.nodes} nodes reach the goal ({facts['plan_ms']:.1f} ms)"

    steps.step("plan", tree_path, plan)
    tree = holder["tree"]
    facts["reach"] = _recorded_reach(tree_path)
    runs: dict[str, RunResult] = {}

    def point_point() -> str:
        for index, start in enumerate(demo.starts):
            driver = execute.sim_driver(config, np.array([*start.xy, 0.0, 0.0]))
            runs[f"point_point_{index + 1}"] = _logged_run(
                out / f"point_point_{index + 1}.h5", config, tree_path,
                lambda tick, d=driver: execute.supervise(config, library, tree, d, occupancy=occupancy, on_tick=tick), driver,
            )
        reached = sum(r.success for k, r in runs.items() if k.startswith("point_point"))
        return f"{reached} of {len(demo.starts)} runs reached the goal"

    steps.step("point-point", out / "point_point_1.h5", point_point)

    def drag() -> str:
        driver = execute.sim_driver(config, np.array([*demo.drag_start.xy, 0.0, 0.0]), [demo.drag])
        runs["drag"] = result = _logged_run(
            out / "drag.h5", config, tree_path,
            lambda tick: execute.supervise(config, library, tree, driver, occupancy=occupancy, on_tick=tick), driver,
        )
        return f"{result.outcome}; {result.events.count('domain_exit')} domain exits, {result.events.count('switch')} switches"

    steps.step("drag", out / "drag.h5", drag)
    loop_map = library_stage.read_map(map_path(demo.surveillance_map))
    loop_library_path, loop_graph_path = _library(steps, config, verified_path, loop_map, "library_loop", "graph_loop")
    loop_library, loop_occupancy, _ = load_library(loop_library_path)
    loop_graph, _ = load_graph(loop_graph_path)
    loop_planner = plan_stage.planner(config, loop_library, loop_graph, loop_occupancy)

    def surveillance() -> str:
        driver = execute.sim_driver(config, np.array([*demo.surveillance_start.xy, 0.0, 0.0]))
        runs["surveillance"] = result = _logged_run(
            out / "surveillance.h5", config, loop_graph_path,
            lambda tick: run_surveillance(driver, loop_planner, demo.surveillance, config.supervisor, config.execution,
                                          approach=execute.approach_for(config, loop_library, loop_occupancy),
                                          on_tick=tick),
            driver,
        )
        facts["replan_ms_median"] = 1e3 * float(np.median(result.replan_wall_s)) if result.replan_wall_s.size else 0.0
        return (f"{result.outcome}; {result.goals_reached} of {demo.surveillance.visits} goals, "
                f"replanning {facts['replan_ms_median']:.2f} ms median")

    steps.step("surveillance", out / "surveillance.h5", surveillance)
    figures = _figures(steps, config, out, primitives_path, verified_path, library, occupancy, graph, tree, runs,
                       loop_library, loop_occupancy)
    facts.update(
        palette=len(library.palette), instances=len(library), edges=graph.edges, coverage=library.coverage,
        outcomes={name: run.outcome for name, run in runs.items()},
        handover_jump_deg=max((float(np.degrees(r.jumps_at("handover")).max(initial=0.0)) for k, r in runs.items()
                               if k.startswith("point_point")), default=0.0),
    )
    del library_artifact
    return DemoReport(steps=tuple(steps.reports), figures=tuple(figures), facts=facts)


def _recorded_reach(tree_path: Path) -> dict[str, float]:
    """The reach fractions stored in a tree artifact (empty for a tree planned without a map)."""
    with open_artifact(tree_path, "tree") as artifact:
        attrs = artifact.attrs("/")
    return {key[len("reach_"):]: float(value) for key, value in attrs.items() if key.startswith("reach_")}


def _library(steps: _Steps, config: Config, verified_path: Path, occupancy, library_name: str,  # type: ignore[no-untyped-def]
             graph_name: str) -> tuple[Path, Path]:
    library_yaml = sections_yaml(config, *library_stage.INSTANTIATE_SECTIONS) + f"map_sha256: {occupancy.sha256}\n"

    def instantiate(path: Path) -> str:
        policies, ladder, source = load_verified(verified_path)
        library = library_stage.run_instantiate(config, policies, occupancy, ladder=ladder)
        save_library(path, library, occupancy, config_yaml=library_yaml,
                     inputs=[input_record(source, relative_to=path.parent)])
        return f"{len(library)} instances, coverage {library.coverage:.1%}"

    library_path = steps.stage(library_name, "library", library_yaml, [verified_path], instantiate)

    def link(path: Path) -> str:
        library, _, source = load_library(library_path)
        graph = library_stage.run_graph(config, library)
        save_graph(path, graph, config_yaml=sections_yaml(config, *library_stage.GRAPH_SECTIONS),
                   inputs=[input_record(source, relative_to=path.parent)])
        return f"{graph.nodes} nodes, {graph.edges} edges"

    graph_path = steps.stage(graph_name, "graph", sections_yaml(config, *library_stage.GRAPH_SECTIONS), [library_path],
                             link)
    return library_path, graph_path


def _logged_run(path: Path, config: Config, upstream: Path, work: Callable[[Callable[[TickRecord], None]], RunResult],
                driver: Any) -> RunResult:
    with open_artifact(upstream) as source:
        record = input_record(source, relative_to=path.parent)
    log = RunLogWriter(path, driver="sim", config_yaml=sections_yaml(config, *execute.SECTIONS), inputs=[record])

    def tick(record: TickRecord) -> None:
        log.tick(record.time_s, record.state, record.lean_reference, record.policy, record.obstacles)
        for event in record.events:
            log.event(event.time_s, event.kind, event.node, event.reason)

    try:
        with driver:
            result = work(tick)
    except BaseException:
        log.abort()
        raise
    log.finish(result.outcome, result.message, goals_reached=result.goals_reached, arrival_s=result.arrival_s)
    return result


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
