"""Stage ``sim2sim``: the demo's experiments on the sim driver and on MuJoCo, side by side.

The same tree, the same starts, the same scripted drag and the same
surveillance task run once on the project's Lagrangian model (the ``sim``
driver: no slip, no yaw, ideal rolling) and once on the MuJoCo ballbot (the
``mujoco`` driver: soft rolling contact with friction and slip, a body that
can yaw, a yaw drive); optionally a seeded push campaign on both with the
same pushes (:func:`ballbotnav.experiments.campaign.run_campaign`).

Per experiment and driver: outcome, arrival time, peak lean, fall; per
experiment: the RMS and largest distance between the two robots' positions at
equal robot time (over the time both runs last), and on MuJoCo the slip of
the ball on the floor — the speed of the ball's surface over the floor at the
contact (zero when rolling), beside the ground speed of the ball centre and
the surface speed ``r |w_xy|`` of the ball.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from ballbotnav.drivers.settings import ScriptedForce
from ballbotnav.experiments import campaign
from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap
from ballbotnav.planning.planner import Planner, PlanTree
from ballbotnav.runtime.execution import RunResult
from ballbotnav.stages import execute
from ballbotnav.stages.settings import Config
from ballbotnav.types import FloatArray, ProgressCallback

__all__ = ["DRIVERS", "DriverRun", "Experiment", "Sim2SimReport", "run_sim2sim"]

TASK = "sim2sim"
DRIVERS: tuple[execute.SimulatorName, ...] = ("sim", "mujoco")
"""The two simulated robots compared, reference first."""


@dataclasses.dataclass(frozen=True)
class DriverRun:
    """One experiment on one driver.

    Attributes
    ----------
    outcome : str
        The run's outcome (``reached_goal``, ``fell``, ``balancing``, ...).
    arrival_s : float | None
        Robot time of the last goal reached (s), None if none was.
    goals_reached : int
        Goals reached (1 for a point-point run that arrived).
    peak_lean_deg : float
        Largest ``hypot(roll, pitch)`` over the run (deg).
    fell : bool
        The lean went beyond the model's balancing lean limit.
    duration_s : float
        Robot time of the run (s).
    max_slip_m_s, slip_distance_m, travel_m, max_ground_speed_m_s, max_surface_speed_m_s : float | None
        MuJoCo only (None on the sim driver, which cannot slip): the largest
        slip speed of the ball's contact, the slip integrated over the run,
        the distance the ball centre went, and the largest ground and
        surface speeds.
    max_friction_use : float | None
        MuJoCo only: the largest tangential over normal force of the floor
        contact, the least friction coefficient under which the run would
        have rolled throughout.
    max_yaw_deg : float | None
        MuJoCo only: the largest body yaw from the start heading (deg).
    """

    outcome: str
    arrival_s: float | None
    goals_reached: int
    peak_lean_deg: float
    fell: bool
    duration_s: float
    max_slip_m_s: float | None = None
    slip_distance_m: float | None = None
    travel_m: float | None = None
    max_ground_speed_m_s: float | None = None
    max_surface_speed_m_s: float | None = None
    max_friction_use: float | None = None
    max_yaw_deg: float | None = None

    @property
    def reached_goal(self) -> bool:
        """The run reached its goal (all goals, for surveillance) without falling."""
        return self.outcome == "reached_goal" and not self.fell


@dataclasses.dataclass(frozen=True)
class Experiment:
    """One experiment on both drivers, and how far apart the two robots went.

    Attributes
    ----------
    name : str
        ``point_point_1`` ... , ``drag``, ``surveillance``.
    runs : dict[str, DriverRun]
        By driver name (:data:`DRIVERS`).
    rms_deviation_m, max_deviation_m : float
        RMS and largest distance between the two positions at equal robot
        time, over the ticks both runs have (m).
    compared_s : float
        The robot time those ticks span (s).
    """

    name: str
    runs: dict[str, DriverRun]
    rms_deviation_m: float
    max_deviation_m: float
    compared_s: float

    def row(self) -> dict[str, Any]:
        """Plain values, for JSON and the table."""
        out: dict[str, Any] = {"experiment": self.name}
        for name, run in self.runs.items():
            out[name] = dataclasses.asdict(run)
        out.update(rms_deviation_m=self.rms_deviation_m, max_deviation_m=self.max_deviation_m,
                   compared_s=self.compared_s)
        return out


@dataclasses.dataclass(frozen=True)
class Sim2SimReport:
    """The experiments and, if run, the push campaigns of both drivers."""

    experiments: tuple[Experiment, ...]
    campaigns: dict[str, campaign.CampaignReport]
    mujoco: dict[str, Any]

    @property
    def success(self) -> bool:
        """Every experiment reached its goal without a fall on both drivers."""
        return all(run.reached_goal for e in self.experiments for run in e.runs.values())

    def summary(self) -> dict[str, Any]:
        """Plain values, for JSON."""
        return {
            "mujoco": self.mujoco,
            "success": self.success,
            "experiments": [e.row() for e in self.experiments],
            "campaigns": {name: _campaign_summary(report) for name, report in self.campaigns.items()},
        }


def _campaign_summary(report: campaign.CampaignReport) -> dict[str, Any]:
    summary = report.summary()
    summary.pop("rows")
    summary["peak_lean_deg_max"] = max((r.peak_lean_deg for r in report.rows), default=0.0)
    return summary


def _driver_run(config: Config, result: RunResult, driver: execute.SimulatorName, robot: Any) -> DriverRun:
    state = np.asarray(result.state, dtype=float).reshape(-1, 8)
    lean = np.degrees(np.hypot(state[:, 4], state[:, 5])) if state.size else np.zeros(1)
    peak = float(lean.max())
    slip: dict[str, float] = {}
    if driver == "mujoco":
        record = robot.slip
        slip = {
            "max_slip_m_s": record.max_slip_m_s, "slip_distance_m": record.slip_distance_m,
            "travel_m": record.travel_m, "max_ground_speed_m_s": float(record.ground_speed.max(initial=0.0)),
            "max_surface_speed_m_s": float(record.surface_speed.max(initial=0.0)),
            "max_friction_use": record.max_friction_use,
            "max_yaw_deg": float(np.degrees(record.max_yaw_rad)),
        }
    return DriverRun(
        outcome=result.outcome, arrival_s=result.arrival_s if result.goals_reached else None,
        goals_reached=int(result.goals_reached), peak_lean_deg=peak,
        fell=peak > config.model.balancing_lean_limit_deg or result.outcome == "fell",
        duration_s=float(result.duration_s), **slip,
    )


def deviation(a: RunResult, b: RunResult) -> tuple[float, float, float]:
    """RMS and largest distance (m) between two runs' positions at equal robot time, and the time compared (s).

    Both runs tick at the same period from the same start time, so tick ``k``
    of one is tick ``k`` of the other; the comparison stops where the shorter
    run ends.
    """
    n = min(len(a.t), len(b.t))
    if n == 0:
        return 0.0, 0.0, 0.0
    distance = np.hypot(*(np.asarray(a.state)[:n, :2] - np.asarray(b.state)[:n, :2]).T)
    return float(np.sqrt(np.mean(distance**2))), float(distance.max()), float(a.t[n - 1] - a.t[0])


def run_sim2sim(
    config: Config,
    library: Library,
    tree: PlanTree,
    occupancy: OccupancyMap,
    loop_planner: Planner | None = None,
    *,
    pushes: int = 0,
    seed: int = 0,
    max_force: float = campaign.DEFAULT_MAX_FORCE_N,
    progress: ProgressCallback | None = None,
) -> Sim2SimReport:
    """The demo's experiments (and a push campaign) on the sim and the mujoco drivers.

    Parameters
    ----------
    config
        Settings: the ``demo`` section's starts, drag and surveillance task,
        the ``sim`` section for both drivers, the ``mujoco`` section for MuJoCo.
        Runs go as fast as they can (``sim.real_time`` is ignored).
    library, tree, occupancy
        The lab library, the tree to the demo goal, and the map.
    loop_planner
        The planner of the surveillance library (the demo's ``lab_loop`` map);
        None leaves the surveillance loops out.
    pushes
        Pushed runs of the campaign on each driver (0: none).
    seed, max_force
        The campaign's seed and largest push (N).
    progress
        Called with ``("sim2sim", done, total)`` after each run (campaign runs not counted).

    Returns
    -------
    Sim2SimReport

    Raises
    ------
    DriverError
        If the ``mujoco`` package is not installed.
    """
    report = progress or (lambda task, done, total: None)
    config = dataclasses.replace(config, sim=dataclasses.replace(config.sim, real_time=False))
    demo = config.demo
    jobs: list[tuple[str, FloatArray, tuple[ScriptedForce, ...], Callable[[Any], RunResult]]] = []

    def point_point(driver: Any) -> RunResult:
        return execute.supervise(config, library, tree, driver, occupancy=occupancy)

    for index, start in enumerate(demo.starts):
        jobs.append((f"point_point_{index + 1}", np.array([*start.xy, 0.0, 0.0]), (), point_point))
    jobs.append(("drag", np.array([*demo.drag_start.xy, 0.0, 0.0]), (demo.drag,), point_point))
    if loop_planner is not None:
        def surveillance(driver: Any) -> RunResult:
            return execute.patrol(config, loop_planner, demo.surveillance, driver)

        jobs.append(("surveillance", np.array([*demo.surveillance_start.xy, 0.0, 0.0]), (), surveillance))
    experiments = []
    total = len(jobs) * len(DRIVERS)
    done = 0
    for name, start, forces, work in jobs:
        results: dict[str, RunResult] = {}
        runs: dict[str, DriverRun] = {}
        for driver_name in DRIVERS:
            driver = execute.simulated_driver(config, driver_name, start, forces)
            with driver:
                results[driver_name] = work(driver)
            runs[driver_name] = _driver_run(config, results[driver_name], driver_name, driver.robot)
            done += 1
            report(TASK, done, total)
        rms, worst, span = deviation(results["sim"], results["mujoco"])
        experiments.append(Experiment(name=name, runs=runs, rms_deviation_m=rms, max_deviation_m=worst,
                                      compared_s=span))
    campaigns = {}
    if pushes > 0:
        for driver_name in DRIVERS:
            campaigns[driver_name] = campaign.run_campaign(
                config, library, tree, occupancy, pushes, seed, max_force=max_force, driver=driver_name
            )
    mujoco = dataclasses.asdict(config.mujoco)
    mujoco["drive_friction_on"] = bool(config.sim.plant.friction)
    return Sim2SimReport(experiments=tuple(experiments), campaigns=campaigns, mujoco=mujoco)

