"""The ``mujoco`` driver: the ballbot in the MuJoCo physics engine, behind the sim driver's interface.

:class:`MujocoRobot` is the robot side: the MJCF model of
:mod:`ballbotnav.drivers.mujoco_model` (rolling contact with friction and
slip, a body that can yaw, a yaw drive) under the same inner balancing loop
as the sim driver — :class:`~ballbotnav.control.balancing.BalancingController`
at the model's inner rate, fed the state estimate made from the MuJoCo state
(ball position and velocity, body roll and pitch and their rates) — with the
same modes, lean limit, scripted forces and seeded sensor noise as
:class:`~ballbotnav.drivers.sim.SimulatedRobot`. :class:`MujocoDriver` is the
:class:`~ballbotnav.drivers.sim.SimDriver` (ticks, watchdog, pacing,
obstacles) on a :class:`MujocoRobot`.

``mujoco`` is an optional dependency (``pip install -e '.[mujoco]'``): it is
imported when a :class:`MujocoPlant` is built, never at package import, and a
missing package is a :class:`~ballbotnav.errors.DriverError` naming the extra.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.settings import BalancingConfig
from ballbotnav.drivers.mujoco_model import (
    MujocoConfig,
    body_world_omega,
    heading,
    lean_from_axis,
    lean_rotation,
    mjcf,
    rotate_lean,
    rotate_xy,
)
from ballbotnav.drivers.settings import PlantConfig, SimDriverConfig
from ballbotnav.drivers.sim import FALLEN_LEAN_RAD, ModedRobot, SimDriver
from ballbotnav.errors import DriverError
from ballbotnav.maps.obstacles import Obstacle
from ballbotnav.model.params import BallbotParams
from ballbotnav.runtime.driver import DriverMode
from ballbotnav.types import FloatArray, FullState

__all__ = ["MujocoDriver", "MujocoPlant", "MujocoRobot", "SlipRecord", "import_mujoco"]


def import_mujoco() -> Any:
    """The ``mujoco`` module.

    Raises
    ------
    DriverError
        If it is not installed, naming the extra that installs it.
    """
    try:
        import mujoco  # noqa: PLC0415 - optional extra, imported only by the mujoco driver
    except ImportError:
        raise DriverError(
            "mujoco driver: the mujoco package is not installed (pip install -e '.[mujoco]')"
        ) from None
    return mujoco


class MujocoPlant:
    """The MuJoCo model and data of one ballbot, with the project's state map.

    Parameters
    ----------
    params
        Physical parameters (``model`` section).
    config
        MuJoCo physics (``mujoco`` section).
    joint_friction
        Give the ball joint the model's dry and viscous friction.

    Attributes
    ----------
    model, data
        The ``mujoco.MjModel`` and ``mujoco.MjData``.
    """

    def __init__(self, params: BallbotParams, config: MujocoConfig, *, joint_friction: bool = True) -> None:
        mj = import_mujoco()
        self._mj = mj
        self.params = params
        self.config = config
        self.model = mj.MjModel.from_xml_string(mjcf(params, config, joint_friction=joint_friction))
        self._coulomb = joint_friction and config.drive_friction == "model"
        self.data = mj.MjData(self.model)
        self._ball = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, "ball")
        self._body = mj.mj_name2id(self.model, mj.mjtObj.mjOBJ_BODY, "body")
        self._buffer6 = np.zeros(6)
        self._quat = np.zeros(4)

    # ---------------------------------------------------------------- state
    def set_state(self, x: FullState, yaw: float = 0.0) -> None:
        """Place the robot at a full state ``[x, y, x', y', roll, pitch, roll', pitch']``, rolling without slip.

        The ball rests on the floor with its contact point at rest
        (angular velocity ``(-y', x', 0) / r``); the body has the lean, the
        lean rates and the heading ``yaw`` (rad), not turning about the vertical.
        """
        mj, d, r = self._mj, self.data, self.params.ball_radius_m
        x = np.asarray(x, dtype=float).reshape(8)
        mj.mj_resetData(self.model, d)
        d.qpos[0:3] = [x[0], x[1], r]
        d.qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
        ball_omega = np.array([-x[3], x[2], 0.0]) / r
        d.qvel[0:3] = [x[2], x[3], 0.0]
        d.qvel[3:6] = ball_omega  # the ball frame is the world frame at identity orientation
        rotation = lean_rotation(float(x[4]), float(x[5]), yaw)
        mj.mju_mat2Quat(self._quat, rotation.reshape(-1))
        d.qpos[7:11] = self._quat
        d.qvel[6:9] = rotation.T @ (body_world_omega(x) - ball_omega)  # ball joint: relative, body frame
        mj.mj_forward(self.model, d)

    def full_state(self, heading: float = 0.0) -> FullState:
        """(8,) the true ``[x, y, x', y', roll, pitch, roll', pitch']`` from the MuJoCo state.

        Parameters
        ----------
        heading
            Express the state in world axes turned by this angle (rad) about
            the vertical: the robot's own axes when it is its yaw.
        """
        d = self.data
        rotation = d.xmat[self._body].reshape(3, 3)
        axis, omega = rotation[:, 2], self.body_omega()
        position, velocity = d.qpos[0:2], d.qvel[0:2]
        if heading:
            turn = lean_rotation(0.0, 0.0, -heading)
            axis, omega = turn @ axis, turn @ omega
            position, velocity = rotate_xy(position, -heading), rotate_xy(velocity, -heading)
        shape = lean_from_axis(axis, omega)
        return np.array([position[0], position[1], velocity[0], velocity[1], *shape])

    def body_rotation(self) -> FloatArray:
        """(3, 3) body-to-world rotation."""
        return self.data.xmat[self._body].reshape(3, 3).copy()

    def body_omega(self) -> FloatArray:
        """(3,) world angular velocity of the body (rad/s)."""
        self._mj.mj_objectVelocity(self.model, self.data, self._mj.mjtObj.mjOBJ_BODY, self._body, self._buffer6, 0)
        return self._buffer6[0:3].copy()

    def ball_omega(self) -> FloatArray:
        """(3,) world angular velocity of the ball (rad/s)."""
        self._mj.mj_objectVelocity(self.model, self.data, self._mj.mjtObj.mjOBJ_BODY, self._ball, self._buffer6, 0)
        return self._buffer6[0:3].copy()

    def yaw(self) -> float:
        """Heading of the body (rad), :func:`~ballbotnav.drivers.mujoco_model.heading`."""
        return heading(self.data.xmat[self._body])

    def slip_velocity(self) -> FloatArray:
        """(2,) horizontal velocity of the ball's surface at the floor contact (m/s): zero when rolling."""
        v = self.data.qvel[0:2]
        w = self.ball_omega()
        r = self.params.ball_radius_m
        # contact point at -r e_z from the centre: v + w x (-r e_z) = v + r (-w_y, w_x)
        return np.array([v[0] - r * w[1], v[1] + r * w[0]])

    def friction_use(self) -> float:
        """Tangential over normal force of the ball's floor contact: the least μ that holds it now (0 airborne)."""
        d, mj = self.data, self._mj
        normal = tangential = 0.0
        for i in range(d.ncon):
            mj.mj_contactForce(self.model, d, i, self._buffer6)
            normal += float(self._buffer6[0])
            tangential += math.hypot(float(self._buffer6[1]), float(self._buffer6[2]))
        return tangential / normal if normal > 0.0 else 0.0

    def surface_speed(self) -> float:
        """Speed of the ball's surface relative to its centre at the contact, ``r |(w_x, w_y)|`` (m/s)."""
        w = self.ball_omega()
        return self.params.ball_radius_m * math.hypot(float(w[0]), float(w[1]))

    @property
    def time_s(self) -> float:
        """MuJoCo time (s)."""
        return float(self.data.time)

    # -------------------------------------------------------------- control
    def step(
        self, torque: FloatArray, yaw_torque: float, force: FloatArray, steps: int, heading: float = 0.0
    ) -> None:
        """Hold the drive torques and the force on the body for ``steps`` MuJoCo steps.

        Parameters
        ----------
        torque
            (2,) ball-drive torques ``[tau_x, tau_y]`` (N·m), project convention,
            in world axes turned by ``heading``.
        yaw_torque
            Yaw-drive torque on the body about the world vertical (N·m).
        force
            (2,) horizontal force on the body centre of mass (N).
        steps
            MuJoCo steps.
        heading
            The axes of ``torque`` (rad about the vertical from the world's).
        """
        d = self.data
        world = np.array([torque[1], -torque[0], yaw_torque])  # torque of the drive on the body
        if heading:
            world = lean_rotation(0.0, 0.0, heading) @ world
        d.ctrl[:] = self.body_rotation().T @ world
        d.xfrc_applied[self._body, 0:2] = force
        p = self.params
        for _ in range(steps):
            if self._coulomb:  # the model's Coulomb law on the ball drive's relative rates, each step
                d.qfrc_applied[6:8] = -p.coulomb_friction_nm * np.tanh(d.qvel[6:8] / p.coulomb_smoothing_rad_s)
            self._mj.mj_step(self.model, d)
        self._mj.mj_forward(self.model, d)  # positions, orientations and velocities of the new state


@dataclasses.dataclass(frozen=True)
class SlipRecord:
    """Slip of the ball on the floor (and the body's yaw), sampled once per outer step.

    Attributes
    ----------
    t : ndarray (T,)
        Sample times (s).
    slip_speed : ndarray (T,)
        Speed of the ball's surface over the floor at the contact (m/s).
    ground_speed : ndarray (T,)
        Speed of the ball centre over the floor (m/s).
    surface_speed : ndarray (T,)
        Speed of the ball's surface relative to its centre, ``r |w_xy|`` (m/s).
    friction_use : ndarray (T,)
        Tangential over normal force of the floor contact: the friction
        coefficient the motion needs at that instant (it slips where this
        reaches ``mujoco.friction``).
    yaw : ndarray (T,)
        Body heading relative to the start (rad), which the Lagrangian model
        does not have and the yaw drive holds.
    """

    t: FloatArray
    slip_speed: FloatArray
    ground_speed: FloatArray
    surface_speed: FloatArray
    friction_use: FloatArray
    yaw: FloatArray

    @property
    def max_yaw_rad(self) -> float:
        """Largest ``|yaw|`` (rad), 0 without samples."""
        return float(np.abs(self.yaw).max()) if self.yaw.size else 0.0

    @property
    def max_friction_use(self) -> float:
        """Largest :attr:`friction_use`, 0 without samples."""
        return float(self.friction_use.max()) if self.friction_use.size else 0.0

    @property
    def max_slip_m_s(self) -> float:
        """Largest slip speed (m/s), 0 without samples."""
        return float(self.slip_speed.max()) if self.slip_speed.size else 0.0

    @property
    def slip_distance_m(self) -> float:
        """Slip speed integrated over the samples (m): how far the contact slid in all."""
        if self.t.size < 2:
            return 0.0
        return float(np.sum(self.slip_speed[1:] * np.diff(self.t)))

    @property
    def travel_m(self) -> float:
        """Ground speed integrated over the samples (m): how far the ball centre went."""
        if self.t.size < 2:
            return 0.0
        return float(np.sum(self.ground_speed[1:] * np.diff(self.t)))


class MujocoRobot(ModedRobot):
    """The MuJoCo ballbot under the inner balancing loop, with modes, forces and noise.

    The same robot as :class:`~ballbotnav.drivers.sim.SimulatedRobot` (modes,
    lean clipping, hold position, scripted forces, seeded noise, a fall beyond
    45° freezing the run in STOP), with MuJoCo's physics instead of the
    Lagrangian model. Every inner period the balancing law is evaluated on
    the (noisy) state estimate in the robot's own axes (world axes turned by
    its yaw, as its motors, their friction and its sensors are), the yaw
    drive holds the start heading, and the torques are held over the
    period's MuJoCo steps.

    Parameters
    ----------
    params, balancing, plant
        As for :class:`~ballbotnav.drivers.sim.SimulatedRobot`; ``plant.friction``
        gives the ball joint the drive friction (``mujoco.drive_friction``) and the
        controller its compensation; ``plant.jit`` is ignored.
    config
        MuJoCo physics.
    step_s
        Time advanced by :meth:`advance`, a multiple of the inner period.
    initial_state
        (8,) start state; overrides ``plant.initial_state``.
    """

    def __init__(
        self,
        params: BallbotParams,
        balancing: BalancingConfig,
        plant: PlantConfig,
        config: MujocoConfig,
        *,
        step_s: float,
        initial_state: FullState | None = None,
    ) -> None:
        self.params = params
        self.plant = plant
        self.config = config
        dt = params.inner_period_s
        self._inner = int(round(step_s / dt))
        if self._inner < 1 or abs(self._inner * dt - step_s) > 1e-9:
            raise ValueError(f"step_s = {step_s:g} must be a positive integer multiple of the inner period {dt:g}")
        self._substeps = config.substeps(dt)
        self._dt = dt
        self.step_s = self._inner * dt
        self.controller = BalancingController(params, balancing, friction=plant.friction)
        self.physics = MujocoPlant(params, config, joint_friction=plant.friction)
        x0 = np.array(plant.initial_state if initial_state is None else initial_state, dtype=float)
        self._start(x0)
        self.physics.set_state(self._x, math.radians(config.start_heading_deg))
        self._x = self.physics.full_state()
        self._yaw0 = self.physics.yaw()
        self._slip: list[tuple[float, float, float, float, float, float]] = []
        self._record_slip()

    @property
    def yaw(self) -> float:
        """Body heading relative to the start (rad)."""
        return self.physics.yaw() - self._yaw0

    @property
    def slip(self) -> SlipRecord:
        """The slip of the ball on the floor so far, one sample per step."""
        values = np.array(self._slip, dtype=float).reshape(-1, 6)
        return SlipRecord(t=values[:, 0], slip_speed=values[:, 1], ground_speed=values[:, 2],
                          surface_speed=values[:, 3], friction_use=values[:, 4], yaw=values[:, 5])

    def advance(self) -> None:
        """Run the inner loop over one step of :attr:`step_s`."""
        if self._fallen:
            self._steps += 1
            return
        m, dt = self._inner, self._dt
        force = self._forces(dt, m)
        noise = None if self._std is None else self._rng.normal(size=(m, 8)) * self._std
        navigating = self._mode is DriverMode.NAVIGATE
        lean = self._lean if navigating else np.zeros(2)
        hold = None if navigating else self._hold
        cfg, physics = self.config, self.physics
        x = self._x
        for k in range(m):
            # The balancing loop runs in the robot's own axes (its yaw): the drive and its friction turn with it.
            yaw = physics.yaw()
            own = physics.full_state(yaw)
            measured = own if noise is None else own + noise[k]
            torque = self.controller.torque(
                measured, rotate_lean(lean, -yaw), None if hold is None else rotate_xy(hold, -yaw)
            )
            yaw_rate = float(physics.body_omega()[2])
            yaw_torque = -cfg.yaw_stiffness_nm_rad * (yaw - self._yaw0) - cfg.yaw_damping_nms_rad * yaw_rate
            physics.step(torque, yaw_torque, force[k], self._substeps, heading=yaw)
            x = physics.full_state()
            if not np.all(np.isfinite(x)) or np.any(np.abs(x[4:6]) > FALLEN_LEAN_RAD):
                break
        self._settle(x)
        if not self._fallen:
            self._record_slip()

    def _record_slip(self) -> None:
        physics = self.physics
        slip = physics.slip_velocity()
        ground = float(np.hypot(*physics.data.qvel[0:2]))
        self._slip.append((
            self.time_s, float(np.hypot(*slip)), ground, physics.surface_speed(), physics.friction_use(), self.yaw,
        ))


class MujocoDriver(SimDriver):
    """The MuJoCo ballbot behind the driver interface; one outer period per tick.

    Parameters
    ----------
    params
        Physical parameters (default: the CMU ballbot).
    balancing
        Balancing LQR weights (default: the built-in ones).
    config
        Outer period, pacing, watchdog and plant (the ``sim`` section: the
        same settings as the sim driver).
    mujoco
        MuJoCo physics (the ``mujoco`` section).
    initial_state
        (8,) start state; overrides ``config.plant.initial_state``.
    obstacles
        Dynamic obstacles, perceived as by the sim driver.

    Raises
    ------
    DriverError
        If the ``mujoco`` package is not installed.
    """

    def __init__(
        self,
        params: BallbotParams | None = None,
        balancing: BalancingConfig | None = None,
        config: SimDriverConfig | None = None,
        mujoco: MujocoConfig | None = None,
        *,
        initial_state: FullState | None = None,
        obstacles: Sequence[Obstacle] = (),
    ) -> None:
        config = SimDriverConfig() if config is None else config
        robot = MujocoRobot(
            BallbotParams() if params is None else params,
            BalancingConfig() if balancing is None else balancing,
            config.plant,
            MujocoConfig() if mujoco is None else mujoco,
            step_s=config.outer_period_s,
            initial_state=initial_state,
        )
        super().__init__(config=config, obstacles=obstacles, robot=robot)
        self._mujoco_robot = robot

    @property
    def robot(self) -> MujocoRobot:
        """The MuJoCo robot (for logging, slip and tests)."""
        return self._mujoco_robot

    def _check_open(self) -> None:
        if self._closed:
            raise DriverError("mujoco driver: used after close()")
