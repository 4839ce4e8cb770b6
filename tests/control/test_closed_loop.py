"""Closed-loop simulation: recovery from leans and pushes, lean tracking, batching, noise."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference_numbers as reference

from ballbotnav.control.balancing import BalancingController
from ballbotnav.control.closed_loop import ClosedLoopSimulator, Push, simulate
from ballbotnav.control.settings import SensorNoise
from ballbotnav.model.dynamics3d import Ballbot3D
from ballbotnav.model.params import BallbotParams

UPRIGHT_TOL_RAD = math.radians(0.01)  # "back upright"
REST_SPEED_TOL = 1e-3  # m/s and rad/s: "at rest"
HOLD_POSITION_TOL = 0.01  # m from the hold point
TRACK_LEAN_TOL_RAD = math.radians(0.01)
ACCEL_RTOL = 1e-3
BATCH_ATOL = 1e-12

PARAMS = BallbotParams()


@pytest.fixture(scope="module")
def simulator() -> ClosedLoopSimulator:
    return ClosedLoopSimulator(Ballbot3D(PARAMS), BalancingController(PARAMS))


def assert_upright_at_rest(state: np.ndarray, hold: np.ndarray) -> None:
    assert np.abs(state[..., 4:6]).max() < UPRIGHT_TOL_RAD
    assert np.abs(state[..., 6:8]).max() < REST_SPEED_TOL
    assert np.abs(state[..., 2:4]).max() < REST_SPEED_TOL
    assert np.abs(state[..., 0:2] - hold).max() < HOLD_POSITION_TOL


@pytest.mark.parametrize(
    "lean_deg", [(0.0, 5.0), (5.0, 0.0), (-3.0, 4.0)], ids=["pitch", "roll", "both"]
)
def test_recovers_from_a_five_degree_lean(simulator: ClosedLoopSimulator, lean_deg: tuple[float, float]) -> None:
    x0 = np.zeros(8)
    x0[:2] = [1.5, -0.5]
    x0[4:6] = np.radians(lean_deg)
    result = simulator.run(x0, 10.0)
    assert result.success, result.message
    assert result.state.shape == (5001, 8)
    assert result.t[-1] == pytest.approx(10.0)
    assert_upright_at_rest(result.final_state, x0[:2])


@pytest.mark.parametrize("force", [(20.0, 0.0), (0.0, -20.0), (14.1, 14.1)], ids=["x", "y", "diagonal"])
def test_recovers_from_a_push(simulator: ClosedLoopSimulator, force: tuple[float, float]) -> None:
    result = simulator.run(np.zeros(8), 10.0, pushes=[Push(start_s=1.003, duration_s=0.2, force_xy=force)])
    assert result.success, result.message
    peak = np.abs(result.state[:, 4:6]).max()
    assert peak > math.radians(0.2)  # the push did something
    before = result.t < 1.003
    assert np.abs(result.state[before]).max() == 0.0
    assert_upright_at_rest(result.final_state, np.zeros(2))


def test_friction_model_balances_with_compensation() -> None:
    x0 = np.zeros(8)
    x0[5] = math.radians(5.0)
    plant = Ballbot3D(PARAMS, friction=True)
    noise = SensorNoise(shape_std=(0.0005, 0.0005, 0.002, 0.002))
    result = simulate(plant, BalancingController(PARAMS, friction=True), x0, 10.0, noise=noise, seed=1)
    assert result.success, result.message
    assert np.abs(result.state[-500:, 4:6]).max() < math.radians(0.2)
    assert np.abs(result.final_state[:2]).max() < 0.1
    # without compensation the viscous friction destabilises the frictionless LQR
    uncompensated = simulate(plant, BalancingController(PARAMS), x0, 10.0)
    assert not uncompensated.success


def test_tracks_a_constant_lean_reference(simulator: ClosedLoopSimulator) -> None:
    ref = np.radians([1.0, 2.0])  # [roll, pitch]
    calls: list[tuple[float, tuple[int, ...]]] = []

    def lean_reference(t: float, x: np.ndarray) -> np.ndarray:
        calls.append((t, x.shape))
        return np.broadcast_to(ref, (x.shape[0], 2))

    result = simulator.run(np.zeros(8), 3.0, lean_reference=lean_reference)
    assert result.success, result.message
    np.testing.assert_allclose(result.final_state[[5, 4]], ref[[1, 0]], atol=TRACK_LEAN_TOL_RAD)
    np.testing.assert_allclose(result.lean_ref[-1], ref, atol=0)
    # a steady lean accelerates the ball towards the lean (docs/method.md §2.2)
    model = simulator.model
    xdot = model.f(result.final_state, result.torque[-1])
    assert xdot[2] > 0 and xdot[3] > 0
    np.testing.assert_allclose(xdot[[2, 3]] / ref[[1, 0]], reference.LEAN_ACCELERATION_PER_RAD, rtol=0.01)
    times = [t for t, _ in calls]
    np.testing.assert_allclose(np.diff(times[:-1]), simulator.outer_period_s, atol=1e-12)
    assert all(shape == (1, 8) for _, shape in calls)


def test_batch_equals_individual_runs(simulator: ClosedLoopSimulator) -> None:
    rng = np.random.default_rng(0)
    x0 = np.zeros((3, 8))
    x0[:, 4:6] = rng.uniform(-0.05, 0.05, size=(3, 2))
    x0[:, 2:4] = rng.uniform(-0.2, 0.2, size=(3, 2))

    def lean_reference(t: float, x: np.ndarray) -> np.ndarray:
        return 0.02 * np.tanh(-x[:, [3, 2]])  # a little outer loop on velocity

    pushes = [Push(0.5, 0.1, (10.0, 5.0))]
    batch = simulator.run(x0, 2.0, lean_reference=lean_reference, pushes=pushes)
    assert batch.state.shape == (3, 1001, 8)
    assert batch.balanced.shape == (3,)
    for i in range(3):
        single = simulator.run(x0[i], 2.0, lean_reference=lean_reference, pushes=pushes)
        np.testing.assert_allclose(batch.state[i], single.state, atol=BATCH_ATOL)
        np.testing.assert_allclose(batch.torque[i], single.torque, atol=BATCH_ATOL)
        np.testing.assert_allclose(batch.lean_ref[i], single.lean_ref, atol=BATCH_ATOL)


def test_record_stride_subsamples(simulator: ClosedLoopSimulator) -> None:
    x0 = np.zeros(8)
    x0[5] = 0.05
    full = simulator.run(x0, 1.0)
    coarse = simulator.run(x0, 1.0, record_stride=5)
    np.testing.assert_allclose(coarse.t, full.t[::5], atol=1e-12)
    np.testing.assert_allclose(coarse.state, full.state[::5], atol=0)
    np.testing.assert_allclose(coarse.torque[:-1], full.torque[:-1:5], atol=0)


def test_noise_is_seeded(simulator: ClosedLoopSimulator) -> None:
    noise = SensorNoise(position_std=(0.002, 0.002, 0.01, 0.01), shape_std=(0.001, 0.001, 0.005, 0.005))
    x0 = np.zeros(8)
    a = simulator.run(x0, 2.0, noise=noise, seed=42)
    b = simulator.run(x0, 2.0, noise=noise, seed=42)
    c = simulator.run(x0, 2.0, noise=noise, seed=43)
    np.testing.assert_array_equal(a.state, b.state)
    assert not np.array_equal(a.state, c.state)
    assert a.success and np.abs(a.state[:, 4:6]).max() < math.radians(1.0)


def test_a_fall_is_reported(simulator: ClosedLoopSimulator) -> None:
    x0 = np.zeros((2, 8))
    x0[1, 5] = math.radians(25.0)
    result = simulator.run(x0, 2.0)
    assert not result.success
    assert result.balanced.tolist() == [True, False]
    assert "robot 1 at t = 0.000 s" in result.message


def test_push_mean_force_is_exact_off_grid() -> None:
    push = Push(start_s=0.003, duration_s=0.004, force_xy=(10.0, -2.0))
    forces = push.mean_force(0.002 * np.arange(5), 0.002)
    np.testing.assert_allclose(forces[:, 0], [0.0, 5.0, 10.0, 5.0, 0.0])
    # total impulse is preserved
    assert forces.sum(axis=0) * 0.002 == pytest.approx(np.array([10.0, -2.0]) * 0.004)


def test_argument_checks() -> None:
    model, controller = Ballbot3D(PARAMS), BalancingController(PARAMS)
    with pytest.raises(ValueError, match="integer multiple"):
        ClosedLoopSimulator(model, controller, outer_period_s=0.003)
    sim = ClosedLoopSimulator(model, controller)
    with pytest.raises(ValueError, match=r"shape \(8,\) or \(n, 8\)"):
        sim.run(np.zeros(7), 1.0)
    with pytest.raises(ValueError, match=r"shape \(1, 2\)"):
        sim.run(np.zeros(8), 1.0, lean_reference=lambda t, x: np.zeros(3))
    result = sim.run(np.zeros(8), 0.0)
    assert result.state.shape == (1, 8) and result.success


def test_jit_compiled_step_matches_interpreted(simulator: ClosedLoopSimulator) -> None:
    compiled = ClosedLoopSimulator(simulator.model, simulator.controller, jit=True)
    if not compiled.jit_compiled:
        pytest.skip(f"no working C compiler for CasADi JIT: {compiled.jit_error}")
    x0 = np.zeros((4, 8))
    x0[:, 5] = np.linspace(-0.08, 0.08, 4)
    pushes = [Push(0.2, 0.2, (20.0, -10.0))]
    a = simulator.run(x0, 1.0, pushes=pushes)
    b = compiled.run(x0, 1.0, pushes=pushes)
    np.testing.assert_allclose(b.state, a.state, atol=1e-10)


def test_inner_loop_ode_is_the_sampled_loop_in_the_limit(simulator: ClosedLoopSimulator) -> None:
    from ballbotnav.control.closed_loop import inner_loop_ode

    fn = inner_loop_ode(simulator.model, simulator.controller)
    rng = np.random.default_rng(12)
    x = rng.normal(size=(10, 8)) * 0.05
    ref = rng.normal(size=(10, 2)) * 0.03
    expected = simulator.model.f(x, simulator.controller.torque(x, ref))
    np.testing.assert_allclose(np.asarray(fn(x.T, ref.T)).T, expected, atol=1e-9)
    # linearised at rest: the lean follows the reference with the stable lean-loop poles
    import casadi as ca

    xs, rs = ca.SX.sym("x", 8), ca.SX.sym("r", 2)
    a = np.asarray(ca.Function("j", [xs, rs], [ca.jacobian(fn(xs, rs), xs)])(np.zeros(8), np.zeros(2)))
    eig = np.linalg.eigvals(a)
    assert np.sum(np.abs(eig) < 1e-9) == 4  # position and speed are left to the outer loop
    assert np.all(eig[np.abs(eig) >= 1e-9].real < 0)


def test_record_stride_not_dividing_the_steps(simulator: ClosedLoopSimulator) -> None:
    x0 = np.zeros(8)
    x0[5] = 0.05
    full = simulator.run(x0, 0.1)  # 50 steps
    coarse = simulator.run(x0, 0.1, record_stride=7)
    np.testing.assert_allclose(coarse.t, full.t[:50:7], atol=1e-12)
    np.testing.assert_allclose(coarse.state, full.state[:50:7], atol=0)
    np.testing.assert_allclose(coarse.torque, full.torque[:50:7], atol=0)


@pytest.mark.parametrize("batch", [1, 3, 17])
@pytest.mark.parametrize("holding", [False, True], ids=["tracking", "holding"])
def test_in_place_step_equals_casadi_call(simulator: ClosedLoopSimulator, batch: int, holding: bool) -> None:
    """``step`` (evaluated in place on numpy buffers) equals calling the mapped CasADi function on DM."""
    rng = np.random.default_rng(batch)
    m = simulator.inner_steps
    x = rng.normal(scale=0.02, size=(batch, 8))
    ref = rng.normal(scale=0.01, size=(batch, 2))
    hold = rng.normal(size=(batch, 2)) if holding else None
    force = rng.normal(scale=5.0, size=(m, 2))
    noise = rng.normal(scale=1e-3, size=(batch, m, 8))
    states, torques = simulator.step(x, ref, hold=hold, force=force, noise=noise)
    mapped = simulator.step_function.map(batch)
    hold_in = np.zeros((2, batch)) if hold is None else hold.T
    weight = np.full((1, batch), 0.0 if hold is None else 1.0)
    force_in = np.tile(force.T, (1, batch))
    noise_in = noise.transpose(2, 0, 1).reshape(8, batch * m)
    want_states, want_torques = mapped(x.T, ref.T, hold_in, weight, force_in, noise_in)
    np.testing.assert_array_equal(states, np.asarray(want_states).reshape(8, batch, m).transpose(1, 2, 0))
    np.testing.assert_array_equal(torques, np.asarray(want_torques).reshape(2, batch, m).transpose(1, 2, 0))
    # the returned arrays are the caller's: the next step does not overwrite them
    kept = states.copy()
    simulator.step(x + 0.01, ref)
    np.testing.assert_array_equal(states, kept)
