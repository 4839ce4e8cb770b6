"""The ballbot's physics: parameters, planar and 3D dynamics, linearisation.

* :class:`~ballbotnav.model.params.BallbotParams` — the ``model`` config section.
* :class:`~ballbotnav.model.planar.PlanarBallbot` — one vertical plane,
  state ``[theta, phi, theta', phi']``.
* :class:`~ballbotnav.model.dynamics3d.Ballbot3D` — the coupled 3D model,
  state ``[x, y, x', y', roll, pitch, roll', pitch']``, input ``[tau_x, tau_y]``.

Both models are derived from their Lagrangians by CasADi automatic
differentiation (:mod:`ballbotnav.model.lagrangian`).
"""

from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams
from ballbotnav.model.planar import PlanarBallbot

__all__ = ["Ballbot3D", "BallbotParams", "PlanarBallbot"]
