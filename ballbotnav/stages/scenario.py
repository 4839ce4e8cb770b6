"""The ``demo`` config section: the paper's lab scenario and its three experiments."""

from __future__ import annotations

import dataclasses

from ballbotnav.config import MAX_LIST_ITEMS, setting
from ballbotnav.drivers.settings import ScriptedForce
from ballbotnav.runtime.settings import SurveillanceGoal, SurveillanceTask


@dataclasses.dataclass(frozen=True)
class Point:
    """A position on the map."""

    x: float = setting(0.0, unit="m", doc="x")
    y: float = setting(0.0, unit="m", doc="y")

    @property
    def xy(self) -> tuple[float, float]:
        """``(x, y)`` (m)."""
        return (self.x, self.y)


_LOOP = SurveillanceTask(
    goals=(
        SurveillanceGoal(position=(2.0, 0.5), velocity=(0.5, 0.0)),
        SurveillanceGoal(position=(3.0, 2.0), velocity=(0.0, 0.5)),
        SurveillanceGoal(position=(1.5, 3.0), velocity=(-0.5, 0.0)),
        SurveillanceGoal(position=(0.5, 1.5), velocity=(0.0, -0.5)),
    ),
    loops=5,
)


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    """The lab scenario of ``ballbotnav demo`` (the ``demo`` config section)."""

    map: str = setting("lab.yaml", doc="map of the point-point runs: a bundled map name (maps/) or a path")
    surveillance_map: str = setting("lab_loop.yaml", doc="map of the surveillance loops (one central box)")
    goal: tuple[float, float] = setting((2.0, 2.0), unit="m", doc="point-point goal, at rest")
    starts: tuple[Point, ...] = setting(
        (Point(0.5, 0.5), Point(3.0, 0.5), Point(0.5, 3.0), Point(3.0, 3.0)), max_items=MAX_LIST_ITEMS,
        min_items=1,
        doc="starts of the point-point runs, at rest",
    )
    drag_start: Point = setting(Point(3.0, 3.0), doc="start of the run with the sideways drag")
    drag: ScriptedForce = setting(
        ScriptedForce(kind="drag", start_s=1.5, duration_s=0.8, force_xy=(0.0, 40.0), ramp_s=0.1),
        doc="the drag: a sideways pull on the body mid-run",
    )
    surveillance_start: Point = setting(Point(0.5, 0.5), doc="where the surveillance robot starts, at rest")
    surveillance: SurveillanceTask = setting(_LOOP, doc="moving goal states visited in loops around the box")
    animation: bool = setting(True, doc="also write an animated GIF of the drag run")
