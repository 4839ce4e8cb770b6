"""The map inflated by the robot's footprint: where the robot may stand, as the library was tested on it.

Planning (the reach estimate) and runs (approach moves) check positions on
the map inflated by the footprint radius that ``instantiate`` used. A library
artifact stores that inflated map beside the map itself, so those stages take
it from there instead of inflating again, which needs SciPy's distance
transform (about 0.2 s of imports for a command that plans in milliseconds).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ballbotnav.library.instances import Library
from ballbotnav.maps.occupancy import OccupancyMap

if TYPE_CHECKING:
    from ballbotnav.stages.sections import PlanSettings
    from ballbotnav.stages.settings import Config

def footprint_radius_m(config: Config | PlanSettings) -> float:
    """The footprint radius (m) the library is instantiated with: ``instantiate``'s, else the model's."""
    radius = config.instantiate.footprint_radius_m
    return float(config.model.footprint_radius_m if radius is None else radius)


def footprint_map(config: Config | PlanSettings, occupancy: OccupancyMap, library: Library | None = None) -> OccupancyMap:
    """``occupancy`` inflated by the configured footprint radius.

    Parameters
    ----------
    config
        Its ``instantiate`` and ``model`` sections give the radius.
    occupancy
        The library's (uninflated) map.
    library
        When it carries the inflated map its instances were tested on
        (:attr:`Library.inflated_map`), for the same map and radius, that map
        is returned as it is.

    Returns
    -------
    OccupancyMap
        Inflated so that its ``inflation_radius_m`` is the footprint radius
        (a map that already carries some inflation is grown by the rest only).
    """
    radius = footprint_radius_m(config)
    return library.footprint_map(occupancy, radius) if library is not None else occupancy.inflated_to(radius)
