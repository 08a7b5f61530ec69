"""The casadi MPC: equivalence with LQR, constraints, targets, disturbance estimate."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import numpy as np
import pytest

from drillctl.controllers import (
    LQRWeights,
    MPCController,
    MPCOptions,
    lqr_design,
    sampled_plant,
)
from drillctl.errors import ConfigError, DataError
from drillctl.parameters import DrillstringParameters, DriveParameters
from drillctl.scenario import Scenario
from drillctl.simulate import simulate

PARAMS = DrillstringParameters()
LUMPED = PARAMS.lumped()
DRIVE = DriveParameters()
UNLIMITED = dataclasses.replace(DRIVE, max_torque=1e12, max_torque_rate=1e15)


def _y(x: np.ndarray) -> np.ndarray:
    """Measurement vector [τ_s, ω_d, ω, θ] of the model state [θ, ω_d, ω]."""
    return np.array([LUMPED.k_T * x[0], x[1], x[2], x[0]])


@pytest.mark.parametrize(
    ("horizon", "solver"),
    [(1, "daqp"), (8, "daqp"), (40, "daqp"), (8, "osqp"), (1, "compiled"), (40, "compiled")],
)
def test_unconstrained_mpc_equals_lqr(horizon: int, solver: str) -> None:
    """With the Riccati terminal cost the first move is the infinite-horizon LQR law
    ``u_s − K (x̂ − x_s)`` for any horizon; K from :func:`lqr_design` (control.dlqr) on the
    same model and weights, the MPC from a QP."""
    weights = LQRWeights(bit_speed_scale=1.0)
    opts = MPCOptions(horizon=horizon, move_block=1, solver=solver, weights=weights)
    mpc = MPCController(PARAMS, UNLIMITED, opts)
    K = lqr_design(PARAMS, UNLIMITED, weights, integral=False).K.ravel()
    rng = np.random.default_rng(7)
    for k in range(30):
        x = rng.normal([2.0, 9.0, 9.0], [2.0, 3.0, 5.0])
        r = 9.0 + rng.normal()
        u = mpc.step(0.01 * k, _y(x), r)
        z = mpc.estimate()
        xs, us = mpc.targets(r, z[3])
        expected = us - K @ (z[:3] - xs)
        assert u == pytest.approx(expected, rel=1e-6, abs=1e-6 * abs(us) + 1e-3)
    assert mpc.stats.n_failures == 0


def test_targets_are_the_steady_rotation_of_the_model() -> None:
    mpc = MPCController(PARAMS, DRIVE)
    r, d = 9.0, 4000.0
    xs, us = mpc.targets(r, d)
    np.testing.assert_allclose(mpc.A @ xs + mpc.Bu * us + mpc.Bd * d, xs, rtol=1e-10, atol=1e-10)
    assert xs[1] == pytest.approx(r) and xs[2] == pytest.approx(r)
    assert xs[0] == pytest.approx((d + LUMPED.c_v * r) / LUMPED.k_T, rel=1e-9)
    assert us == pytest.approx(d + (LUMPED.c_v + DRIVE.viscous_loss) * r, rel=1e-9)


@pytest.mark.parametrize("estimator", ["state", "output"])
def test_constraints_hold_and_the_loop_is_offset_free(estimator: str) -> None:
    """On the sampled linear plant from rest against a 4 kN·m bit torque, with tight
    limits (8 kN·m, 50 kN·m/s): every command within both limits, the limits active,
    the drive at the reference speed at the end, d̂ at the true bit torque.

    (The same case with an unblocked 20-sample horizon diverges: the saturated loop
    pumps the pipe mode; the default move blocking predicts over 1.9 s.)"""
    drive = dataclasses.replace(DRIVE, max_torque=8e3, max_torque_rate=50e3)
    T = 0.01
    mpc = MPCController(PARAMS, drive, MPCOptions(estimator=estimator), sample_time=T)
    P = sampled_plant(PARAMS, drive, T)
    A, B = np.asarray(P.A), np.asarray(P.B)
    x = np.zeros(3)
    d, r, n = 4000.0, 9.0, 4000
    us = []
    for k in range(n):
        u = mpc.step(k * T, _y(x), r)
        us.append(u)
        x = A @ x + B @ np.array([u, d])
    u = np.asarray(us)
    du = np.diff(np.concatenate([[0.0], u]))
    tol = 1e-9 * drive.max_torque
    assert np.max(np.abs(u)) <= drive.max_torque + tol
    assert np.max(np.abs(du)) <= drive.max_torque_rate * T + tol
    assert np.sum(np.abs(u) >= drive.max_torque - 1.0) > 10, "torque limit must be active"
    assert np.sum(np.abs(du) >= drive.max_torque_rate * T - 1.0) > 10, "rate limit must be active"
    assert x[1] == pytest.approx(r, abs=1e-3) and x[2] == pytest.approx(r, abs=1e-3)
    assert mpc.estimate()[3] == pytest.approx(d, rel=1e-3)
    assert mpc.stats.n_solves == n and mpc.stats.n_failures == 0
    assert "SUCCESS" in mpc.last_status


def test_lqr_command_is_deprecated_and_is_the_lqr_law_at_the_estimate() -> None:
    mpc = MPCController(PARAMS, DRIVE, MPCOptions(horizon=5))
    mpc.step(0.0, np.array([1000.0, 9.0, 3.0, 0.7]), 9.0)
    z = mpc.estimate()
    xs, us = mpc.targets(9.0, z[3])
    with pytest.warns(DeprecationWarning, match="lqr_command is deprecated"):
        u = mpc.lqr_command(np.zeros(4), 9.0)
    assert u == us - mpc.K @ (z[:3] - xs)


def test_reset_clears_state_and_statistics() -> None:
    mpc = MPCController(PARAMS, DRIVE, MPCOptions(horizon=10))
    y = np.array([1000.0, 9.0, 3.0, 0.7])
    first = [mpc.step(0.01 * k, y, 9.0) for k in range(5)]
    summary = mpc.stats.summary()
    assert summary["n_solves"] == 5 and summary["solve_time_median"] > 0
    mpc.reset()
    assert mpc.stats.n_solves == 0 and mpc.last_status == "not started"
    assert [mpc.step(0.01 * k, y, 9.0) for k in range(5)] == first


def test_bad_options_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="horizon"):
        MPCOptions(horizon=0)
    with pytest.raises(ConfigError, match="move_block"):
        MPCOptions(move_block=0)
    with pytest.raises(ConfigError, match="solver"):
        MPCOptions(solver="gurobi")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="estimator"):
        MPCOptions(estimator="magic")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="measurement_noise"):
        MPCOptions(measurement_noise=(1.0, 2.0))  # type: ignore[arg-type]
    for bad in (0, 2.5, True):
        with pytest.raises(ConfigError, match="max_iterations"):
            MPCOptions(max_iterations=bad)  # type: ignore[arg-type]


class _Recorder:
    """A controller that passes every sample to ``inner`` and records ``(y, r)``."""

    def __init__(self, inner: MPCController) -> None:
        self.inner, self.sample_time = inner, inner.sample_time
        self.y: list[np.ndarray] = []
        self.r: list[float] = []

    def reset(self) -> None:
        self.inner.reset()
        self.y.clear()
        self.r.clear()

    def step(self, t: float, y: np.ndarray, r: float) -> float:
        self.y.append(np.array(y))
        self.r.append(r)
        return self.inner.step(t, y, r)


def _lqr_with_kalman_filter(
    ys: np.ndarray, rs: np.ndarray, us: np.ndarray, drive: DriveParameters, opts: MPCOptions
) -> np.ndarray:
    """The unconstrained law written out from the MPC's specification, without the MPC:
    a steady-state Kalman filter on [θ, ω_d, ω, d] (python-control's ZOH model and dlqe),
    the steady state at (r, d̂) by a linear solve, and u = u_s − K (x̂ − x_s) with K from
    :func:`lqr_design`.  Fed the measurements ``ys`` (n, 4) and references ``rs`` the loop
    gave the MPC, and the commands ``us`` it applied (the filter's prediction input)."""
    import control

    T = 0.01
    plant = sampled_plant(PARAMS, drive, T)
    A, Bu, Bd = np.asarray(plant.A), np.asarray(plant.B)[:, 0], np.asarray(plant.B)[:, 1]
    K = lqr_design(PARAMS, drive, opts.weights, integral=False).K.ravel()
    Az = np.block([[A, Bd[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]])
    Bz = np.append(Bu, 0.0)
    Cz = np.array([[0.0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 0, 0]])  # ω_d, ω, θ = y[1:4]
    noise = np.asarray(opts.measurement_noise)[[1, 2, 3]]
    G = np.array([[0.0], [0], [0], [1]])
    Lk = np.asarray(
        control.dlqe(Az, G, Cz, np.array([[opts.process_noise_torque**2]]), np.diag(noise**2))[0]
    )
    M = np.zeros((4, 4))  # [A − I, B_u; e_ω_d'] [x_s; u_s] = [−B_d d; r]
    M[:3, :3], M[:3, 3], M[3, 1] = A - np.eye(3), Bu, 1.0
    u = np.empty(len(ys))
    z = np.array([ys[0][3], ys[0][1], ys[0][2], 0.0])  # first sample: the measured state
    for k, (y, r) in enumerate(zip(ys, rs, strict=True)):
        if k:
            zp = Az @ z + Bz * us[k - 1]
            z = zp + Lk @ (y[1:4] - Cz @ zp)
        s = np.linalg.solve(M, np.append(-Bd * z[3], r))
        u[k] = s[3] - K @ (z[:3] - s[:3])
    return u


def test_closed_loop_unconstrained_mpc_is_the_lqr_law() -> None:
    """In :func:`simulate` (hybrid plant, Python sample loop, from rest, speed program
    with ωa = 1 rad/s), with limits far away and no move blocking, every command the
    loop applied is the LQR law with a Kalman filter computed without the MPC from the
    same measurements (the QP, the buffers and the loop's plumbing against a closed form)."""
    weights = LQRWeights(bit_speed_scale=1.0)
    opts = MPCOptions(horizon=8, move_block=1, weights=weights)
    rec = _Recorder(MPCController(PARAMS, UNLIMITED, opts))
    sc = Scenario(table_speed=9.0, speed_amplitude=1.0, speed_frequency=2.0, t_end=3.0)
    res = simulate(PARAMS, sc, drive=UNLIMITED, controller=rec)
    assert res.status.success
    u = res.controller_log["motor_torque"][:-1]  # the last sample is t_end: no command
    ys, rs = np.asarray(rec.y), np.asarray(rec.r)
    assert len(ys) == len(u) == 300
    # the loop gave the controller the plant's state at the sample times
    t = res.controller_log["time"][:-1]
    x = res.states[:, np.searchsorted(res.time, t)]
    np.testing.assert_allclose(ys[:, 2], x[5], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ys[:, 3], x[6] - x[4], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rs, 9.0 + np.sin(2.0 * t), rtol=1e-15)
    expected = _lqr_with_kalman_filter(ys, rs, u, UNLIMITED, opts)
    # the default drive's limits would have been active
    assert np.max(np.abs(u)) > DRIVE.max_torque
    assert np.max(np.abs(np.diff(u, prepend=0.0))) > 5 * DRIVE.max_torque_rate * 0.01
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-9 * np.max(np.abs(u)))
    assert rec.inner.stats.n_failures == 0


@pytest.mark.parametrize("solver", ["compiled", "daqp"])
def test_closed_loop_commands_respect_both_limits(solver) -> None:
    """The same loop with tight limits (8 kN·m, 50 kN·m/s, from rest), with the compiled QP
    inside the kernel and with daqp in the Python loop: every applied command inside both
    limits (the first step counted from the initial command 0; daqp to its 1e-9, the
    compiled active set exactly), both limits active, every QP solved."""
    drive = dataclasses.replace(DRIVE, max_torque=8e3, max_torque_rate=50e3)
    mpc = MPCController(PARAMS, drive, MPCOptions(solver=solver))
    res = simulate(PARAMS, Scenario(table_speed=9.0, t_end=5.0), drive=drive, controller=mpc)
    assert res.status.success
    u = res.controller_log["motor_torque"][:-1]
    du = np.diff(np.concatenate([[0.0], u]))
    step = drive.max_torque_rate * mpc.sample_time
    if solver == "compiled":
        assert np.max(np.abs(u)) <= drive.max_torque
        assert np.max(np.abs(du)) <= step * (1 + 1e-12)
    else:
        tol = 1e-9 * drive.max_torque
        assert np.max(np.abs(u)) <= drive.max_torque + tol
        assert np.max(np.abs(du)) <= step + tol
    assert np.sum(np.abs(u) >= drive.max_torque - 1.0) > 10
    assert np.sum(np.abs(du) >= step - 1.0) > 10
    assert res.controller_stats["n_solves"] == len(u) and res.controller_stats["n_failures"] == 0
    # the motor torque of the output samples is the held command
    np.testing.assert_array_equal(res.motor_torque[1:-1], u[:-1])


def test_measurement_vector_of_the_wrong_length_is_a_data_error() -> None:
    mpc = MPCController(PARAMS, DRIVE)
    with pytest.raises(DataError, match="measurements"):
        mpc.step(0.0, np.array([1.0, 9.0, 9.0]), 9.0)


@pytest.mark.parametrize("solver", ["daqp", "compiled"])
def test_a_copy_continues_exactly_like_the_original(solver: str) -> None:
    """Pickling and deep copies (sweep workers, user code) keep the estimate, the warm
    start and the last command, and give the copy its own solver buffers: stepping
    one copy does not change what another computes."""
    rng = np.random.default_rng(3)
    ys = [_y(rng.normal([2.0, 9.0, 9.0], [1.0, 2.0, 3.0])) for _ in range(20)]
    mpc = MPCController(PARAMS, DRIVE, MPCOptions(horizon=10, solver=solver))  # type: ignore[arg-type]
    for k in range(10):
        mpc.step(0.01 * k, ys[k], 9.0)
    twin = pickle.loads(pickle.dumps(mpc))
    other = copy.deepcopy(mpc)
    other.step(0.1, 0.5 * ys[0], 3.0)
    for k in range(10, 20):
        assert twin.step(0.01 * k, ys[k], 9.0) == mpc.step(0.01 * k, ys[k], 9.0)
    assert twin.stats.status == mpc.stats.status
