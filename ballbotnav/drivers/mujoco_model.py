"""The MuJoCo ballbot: an MJCF model generated from the ``model`` section, and its state map.

The model (docs/drivers.md) is a ball with a free joint on a plane and a body
attached to it by a ball joint at the ball centre:

* **ball** — a sphere of ``ball_radius_m``, ``ball_mass_kg`` and isotropic
  inertia ``ball_inertia_kgm2``, touching the floor through MuJoCo's soft
  contact with Coulomb friction ``mujoco.friction`` (sliding, torsional,
  rolling) and ``mujoco.condim`` contact dimensions: it rolls, and it slips
  when the drive asks more of the contact than friction gives.
* **body** — everything but the ball: ``body_mass_kg`` with its centre of mass
  ``com_height_m`` above the ball centre and inertia
  ``diag(I_xx, I_yy, I_zz)`` about it. Its geometry is visual only (it never
  touches the floor: a lean beyond 45° is a fall and freezes the run, as in
  the sim driver).
* **drive** — three motors on the ball joint, about the body's x, y and z
  axes: the two ball-drive torques of the balancing loop and the yaw drive.
  With joint friction the drive has the model's viscous friction (MuJoCo
  damping, all three axes) and its Coulomb friction: by default the
  identified tanh-smoothed law of the ``model`` section on the two drive
  axes, or MuJoCo's dry friction with stiction on all three
  (``mujoco.drive_friction: stiction``).

The project's coordinates (docs/method.md §2.1) map onto it as follows. The
ball-drive torque ``tau_x`` turns the ball relative to the body about +y
(it drives the relative angle ``theta_x = x / r - pitch``), ``tau_y`` about
-x (``theta_y = y / r - roll``); on the body they are the torque
``(tau_y, -tau_x, tau_yaw)`` in world axes. The lean is the tilt of the body's
z axis ``e = R e_z`` whatever the yaw: ``roll = asin(e_y)``,
``pitch = atan2(e_x, e_z)``, which inverts ``R = R_y(pitch) R_x(-roll)`` of
:mod:`ballbotnav.model.dynamics3d`; a heading turns the body about its own
axis first (``R = R_y(pitch) R_x(-roll) R_z(yaw)``, :func:`lean_rotation`).

Nothing here imports ``mujoco``: the MJCF is text and the state map is numpy,
so the configuration and its documentation work without the optional extra.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

from ballbotnav.config import setting
from ballbotnav.model.params import BallbotParams
from ballbotnav.types import FloatArray, FullState

__all__ = [
    "BODY_VISUAL_HEIGHT_M",
    "MujocoConfig",
    "body_world_omega",
    "heading",
    "lean_from_axis",
    "lean_rotation",
    "mjcf",
    "rotate_lean",
    "rotate_xy",
]

BODY_VISUAL_HEIGHT_M = 2.0
"""The visual body reaches this multiple of the centre-of-mass height above the ball centre."""


@dataclasses.dataclass(frozen=True)
class MujocoConfig:
    """The ``mujoco`` driver's physics: time step, floor contact and yaw drive (the ``mujoco`` section)."""

    timestep_s: float = setting(
        0.001, unit="s", gt=0.0, le=0.01,
        doc="MuJoCo integration step; the model's inner period must be a whole number of steps",
    )
    friction: float = setting(1.0, unit="", gt=0.0, le=10.0, doc="sliding friction coefficient mu of ball and floor")
    torsional_friction_m: float = setting(
        0.01, unit="m", ge=0.0, le=1.0,
        doc="torsional friction of the contact (used when condim >= 4): spin torque per newton of load",
    )
    rolling_friction_m: float = setting(
        0.0001, unit="m", ge=0.0, le=1.0, doc="rolling friction of the contact (used when condim = 6)"
    )
    condim: Literal[3, 4, 6] = setting(
        4, doc="contact dimensions: 3 sliding friction, 4 also torsional (the yaw drive pushes on it), 6 also rolling"
    )
    contact_timeconst_s: float = setting(
        0.004, unit="s", gt=0.0, le=1.0,
        doc="time constant of the soft floor contact (solref); at least twice timestep_s",
    )
    contact_impedance: float = setting(
        0.99, unit="", gt=0.0, lt=1.0, doc="impedance of the floor contact (solimp d0 = dwidth): 1 is rigid"
    )
    cone: Literal["pyramidal", "elliptic"] = setting("elliptic", doc="friction cone of the contact")
    integrator: Literal["Euler", "implicitfast", "RK4"] = setting("implicitfast", doc="MuJoCo integrator")
    drive_friction: Literal["model", "stiction"] = setting(
        "model",
        doc="Coulomb friction of the ball drive: 'model' the identified tanh law of the model section (what the "
        "balancing loop compensates), 'stiction' MuJoCo's dry friction (frictionloss: the joint sticks)",
    )
    yaw_stiffness_nm_rad: float = setting(
        200.0, unit="N m/rad", ge=0.0, le=1.0e4, doc="yaw drive: torque per radian of body yaw from its start heading"
    )
    yaw_damping_nms_rad: float = setting(
        20.0, unit="N m s/rad", ge=0.0, le=1.0e4, doc="yaw drive: torque per rad/s of body yaw rate"
    )
    start_heading_deg: float = setting(
        0.0, unit="deg", ge=-180.0, le=180.0,
        doc="yaw of the body at the start (its drive axes turned from the map's); the yaw drive holds it",
    )

    def __post_init__(self) -> None:
        if self.contact_timeconst_s < 2.0 * self.timestep_s:
            raise ValueError(
                f"contact_timeconst_s = {self.contact_timeconst_s:g} must be at least twice "
                f"timestep_s = {self.timestep_s:g} (MuJoCo's soft contact is unstable below that)"
            )

    def substeps(self, inner_period_s: float) -> int:
        """MuJoCo steps per inner-loop period.

        Raises
        ------
        ValueError
            If the inner period is not a whole number of time steps.
        """
        ratio = inner_period_s / self.timestep_s
        steps = int(round(ratio))
        if steps < 1 or abs(steps - ratio) > 1e-6:
            raise ValueError(
                f"mujoco.timestep_s = {self.timestep_s:g} must divide the inner period "
                f"{inner_period_s:g} s (model.inner_loop_rate_hz) into whole steps"
            )
        return steps


def _f(value: float) -> str:
    return f"{value:.12g}"


def mjcf(params: BallbotParams, config: MujocoConfig, *, joint_friction: bool = True) -> str:
    """The MJCF text of the ballbot on a floor.

    Parameters
    ----------
    params
        Masses, inertias, geometry and joint friction (``model`` section).
    config
        Time step, contact and integrator (``mujoco`` section).
    joint_friction
        Give the ball joint the model's viscous friction (``damping``) and,
        with ``config.drive_friction = "stiction"``, its Coulomb friction as
        MuJoCo's dry friction (``frictionloss``); with ``"model"`` the
        Coulomb part is the tanh law applied by :class:`~ballbotnav.drivers.mujoco_driver.MujocoPlant`.

    Returns
    -------
    str
        An MJCF document with bodies ``ball`` (free joint ``ball_free``) and
        ``body`` (ball joint ``drive``), the floor geom ``floor``, the ball geom
        ``ball_geom`` and motors ``tau_x_body``, ``tau_y_body``, ``tau_yaw``
        on the drive's body-frame x, y and z axes.
    """
    r, l = params.ball_radius_m, params.com_height_m
    i_w = params.ball_inertia_kgm2
    damping = params.viscous_friction_nms if joint_friction else 0.0
    frictionloss = params.coulomb_friction_nm if joint_friction and config.drive_friction == "stiction" else 0.0
    d = config.contact_impedance
    friction = f"{_f(config.friction)} {_f(config.torsional_friction_m)} {_f(config.rolling_friction_m)}"
    top = BODY_VISUAL_HEIGHT_M * l
    return f"""<mujoco model="ballbot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(config.timestep_s)}" gravity="0 0 {_f(-params.gravity_m_s2)}"
          integrator="{config.integrator}" cone="{config.cone}"/>
  <default>
    <geom solref="{_f(config.contact_timeconst_s)} 1" solimp="{_f(d)} {_f(d)} 0.001"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="{friction}" condim="{config.condim}"/>
    <body name="ball" pos="0 0 {_f(r)}">
      <freejoint name="ball_free"/>
      <inertial pos="0 0 0" mass="{_f(params.ball_mass_kg)}" diaginertia="{_f(i_w)} {_f(i_w)} {_f(i_w)}"/>
      <geom name="ball_geom" type="sphere" size="{_f(r)}" friction="{friction}" condim="{config.condim}"/>
      <body name="body" pos="0 0 0">
        <joint name="drive" type="ball" damping="{_f(damping)}" frictionloss="{_f(frictionloss)}"/>
        <inertial pos="0 0 {_f(l)}" mass="{_f(params.body_mass_kg)}"
                  diaginertia="{_f(params.body_inertia_xx_kgm2)} {_f(params.body_inertia_yy_kgm2)} {_f(params.body_inertia_zz_kgm2)}"/>
        <geom name="body_geom" type="capsule" fromto="0 0 {_f(1.2 * r)} 0 0 {_f(top)}" size="{_f(0.8 * r)}"
              contype="0" conaffinity="0" mass="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_x_body" joint="drive" gear="1 0 0 0 0 0"/>
    <motor name="tau_y_body" joint="drive" gear="0 1 0 0 0 0"/>
    <motor name="tau_yaw" joint="drive" gear="0 0 1 0 0 0"/>
  </actuator>
</mujoco>
"""


def lean_rotation(roll: float, pitch: float, yaw: float = 0.0) -> FloatArray:
    """``R_y(pitch) R_x(-roll) R_z(yaw)``: the body orientation of a lean and a heading, (3, 3).

    The heading turns the body about its own axis; the lean then tilts that
    axis, so the lean is the same whatever the heading.
    """
    cr, sr = math.cos(-roll), math.sin(-roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return ry @ rx @ rz


def heading(rotation: FloatArray) -> float:
    """The yaw of a body orientation (rad): ``R = lean_rotation(roll, pitch, yaw)`` solved for ``yaw``."""
    rotation = np.asarray(rotation, dtype=float).reshape(3, 3)
    roll = math.asin(max(-1.0, min(1.0, float(rotation[1, 2]))))
    pitch = math.atan2(float(rotation[0, 2]), float(rotation[2, 2]))
    turn = lean_rotation(roll, pitch).T @ rotation
    return math.atan2(float(turn[1, 0]), float(turn[0, 0]))


def body_world_omega(state: FullState) -> FloatArray:
    """(3,) world angular velocity of the body for the lean rates of a full state (zero yaw rate).

    With ``R = R_y(pitch) R_x(-roll)`` the rates are ``pitch'`` about the world
    y axis and ``-roll'`` about the body x axis after the pitch, ``R_y(pitch) e_x``.
    """
    pitch, roll_rate, pitch_rate = state[5], state[6], state[7]
    return np.array([0.0, pitch_rate, 0.0]) - roll_rate * np.array([math.cos(pitch), 0.0, -math.sin(pitch)])


def lean_from_axis(axis: FloatArray, omega: FloatArray) -> FloatArray:
    """(4,) ``[roll, pitch, roll', pitch']`` from the body's z axis ``e`` (3,) and world angular velocity (3,).

    ``roll = asin(e_y)``, ``pitch = atan2(e_x, e_z)``, differentiated along
    ``e' = omega x e``; independent of the yaw.
    """
    e = np.asarray(axis, dtype=float)
    e_rate = np.cross(np.asarray(omega, dtype=float), e)
    roll = math.asin(max(-1.0, min(1.0, float(e[1]))))
    pitch = math.atan2(float(e[0]), float(e[2]))
    horizontal = float(e[0] ** 2 + e[2] ** 2)
    roll_rate = float(e_rate[1]) / math.sqrt(horizontal)
    pitch_rate = float(e[2] * e_rate[0] - e[0] * e_rate[2]) / horizontal
    return np.array([roll, pitch, roll_rate, pitch_rate])


def rotate_xy(vector: FloatArray, angle: float) -> FloatArray:
    """(..., 2) horizontal vectors turned by ``angle`` (rad) about the vertical."""
    c, s = math.cos(angle), math.sin(angle)
    v = np.asarray(vector, dtype=float)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def rotate_lean(lean: FloatArray, angle: float) -> FloatArray:
    """(..., 2) leans ``[roll, pitch]`` turned by ``angle`` (rad) about the vertical.

    A lean is the horizontal vector ``(pitch, roll)`` the body's axis tilts
    along (pitch towards +x, roll towards +y); turning it is exact to first
    order in the lean.
    """
    v = np.asarray(lean, dtype=float)[..., ::-1]
    return rotate_xy(v, angle)[..., ::-1]
