"""Stage ``design-primitives``: the palette of motion primitives M(d)."""

from __future__ import annotations

from ballbotnav.primitives.palette import design_palette
from ballbotnav.primitives.primitive import PrimitiveSet
from ballbotnav.stages.settings import Config
from ballbotnav.types import ProgressCallback

SECTIONS = ("model", "primitives")
"""Config sections this stage depends on (recorded in its artifact)."""


def run(config: Config, progress: ProgressCallback | None = None) -> PrimitiveSet:
    """Design every primitive of the configured palette.

    Raises
    ------
    InfeasibleError
        If a solve fails; the message names the primitive and IPOPT's status.
    """
    return design_palette(config.primitives, config.model, progress=progress)
