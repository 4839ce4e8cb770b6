"""The ballbot's physics: parameters, planar and 3D dynamics, linearisation.

* :class:`~ballbotnav.model.params.BallbotParams` — the ``model`` config section.
* :class:`~ballbotnav.model.planar.PlanarBallbot` — one vertical plane,
  state ``[theta, phi, theta', phi']``.
* :class:`~ballbotnav.model.dynamics3d.Ballbot3D` — the coupled 3D model,
  state ``[x, y, x', y', roll, pitch, roll', pitch']``, input ``[tau_x, tau_y]``.

Both models are derived from their Lagrangians by CasADi automatic
differentiation (:mod:`ballbotnav.model.lagrangian`).

The three names are imported from their modules on first use: importing
:mod:`ballbotnav.model.params` (which every config section needs) must not
import CasADi, which the two models do.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ballbotnav.model.dynamics3d import Ballbot3D
    from ballbotnav.model.params import BallbotParams
    from ballbotnav.model.planar import PlanarBallbot

__all__ = ["Ballbot3D", "BallbotParams", "PlanarBallbot"]


def __getattr__(name: str) -> type:
    if name == "Ballbot3D":
        from ballbotnav.model.dynamics3d import Ballbot3D

        return Ballbot3D
    if name == "BallbotParams":
        from ballbotnav.model.params import BallbotParams

        return BallbotParams
    if name == "PlanarBallbot":
        from ballbotnav.model.planar import PlanarBallbot

        return PlanarBallbot
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
