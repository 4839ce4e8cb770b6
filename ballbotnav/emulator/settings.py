"""The ``emulator`` config section and its link faults, apart from the emulator.

The configuration (:mod:`ballbotnav.stages.settings`) reads these classes;
production code may import this module and nothing else of the package.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from ballbotnav.config import MAX_HISTORY, setting
from ballbotnav.drivers.serial.protocol import STATE_REPORT_MAX_PERIOD_S
from ballbotnav.drivers.settings import PlantConfig

__all__ = ["Blackout", "EmulatorConfig", "Leg", "LinkDirection", "LinkFaults"]

Leg = Literal["to_robot", "to_host"]
"""One direction of the link."""
LinkDirection = Literal["both", "to_robot", "to_host"]
"""Which direction of the link a fault affects."""


@dataclasses.dataclass(frozen=True)
class Blackout:
    """An interval during which the link passes no frames."""

    start_s: float = setting(0.0, unit="s", ge=0.0, doc="session time when it starts")
    duration_s: float = setting(0.2, unit="s", gt=0.0, doc="how long it lasts")
    direction: LinkDirection = setting("both", doc="'both', 'to_robot' or 'to_host'")
    action: Literal["drop", "delay"] = setting(
        "delay", doc="'drop' the frames, or 'delay' them until the blackout ends"
    )


@dataclasses.dataclass(frozen=True)
class LinkFaults:
    """Faults the emulator injects on its link (the ``emulator.faults`` section)."""

    bit_flip_probability: float = setting(
        0.0, ge=0.0, le=1.0, doc="probability that a byte has one bit flipped"
    )
    drop_probability: float = setting(0.0, ge=0.0, le=1.0, doc="probability that a frame is lost")
    duplicate_probability: float = setting(0.0, ge=0.0, le=1.0, doc="probability that a frame is sent twice")
    direction: LinkDirection = setting("both", doc="direction the random faults (flip, drop, duplicate) act on")
    blackouts: tuple[Blackout, ...] = setting((), doc="scheduled link blackouts")
    vanish_after_s: float | None = setting(
        None, unit="s", ge=0.0, doc="close the pseudo-terminal at this session time (null: never)"
    )
    seed: int | None = setting(None, ge=0, doc="seed of the fault generator (null: the plant's noise seed)")

    @property
    def random_faults(self) -> bool:
        """Any of the per-byte or per-frame random faults is enabled."""
        return self.bit_flip_probability > 0 or self.drop_probability > 0 or self.duplicate_probability > 0

    def affects(self, leg: Leg) -> bool:
        """Whether any fault can touch frames travelling ``leg``."""
        random_here = self.random_faults and self.direction in ("both", leg)
        return random_here or any(b.direction in ("both", leg) for b in self.blackouts)


@dataclasses.dataclass(frozen=True)
class EmulatorConfig:
    """The robot emulator (the ``emulator`` section): clocks, report rate, plant and link faults."""

    time_scale: float = setting(
        1.0, gt=0.0, le=10.0, doc="robot-clock seconds per wall-clock second (0.5: physics in slow motion)"
    )
    report_period_s: float = setting(
        0.005,
        unit="s",
        gt=0.0,
        le=STATE_REPORT_MAX_PERIOD_S,
        doc="wall-clock period of StateReports",
    )
    max_lag_s: float = setting(
        0.05, unit="s", gt=0.0, doc="physics further behind the scaled wall clock than this: the robot clock slips"
    )
    history_limit: int = setting(
        20000, le=MAX_HISTORY, ge=0, doc="applied commands and sent reports kept for inspection (oldest dropped)"
    )
    obstacle_report_period_s: float = setting(
        0.05, unit="s", gt=0.0, le=1.0, doc="wall-clock period of ObstacleReports (the perception rate)"
    )
    detection_range_m: float | None = setting(
        None, unit="m", gt=0.0, doc="dynamic obstacles are perceived within this distance of the robot (null: anywhere)"
    )
    plant: PlantConfig = setting(PlantConfig(), doc="the simulated robot")
    faults: LinkFaults = setting(LinkFaults(), doc="faults injected on the link")


