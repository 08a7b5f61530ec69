"""The MPC with the compiled QP (``solver = "compiled"``): the whole closed loop inside the
kernel against the Python sample loop (bit for bit) and against the casadi/daqp MPC (to
rounding), its limits, and its fallback when the QP stops at the iteration limit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from drillctl.controllers import MPCController, MPCOptions, sampled_plant
from drillctl.measurement import MeasurementModel
from drillctl.parameters import DrillstringParameters, DriveParameters
from drillctl.scenario import Scenario
from drillctl.simulate import simulate

PARAMS = DrillstringParameters()
DRIVE = DriveParameters()
NOISY = MeasurementModel(
    torque_noise_std=50.0, speed_noise_std=0.01, torque_bias=20.0, torque_quantization=1.0,
    delay_samples=2, seed=7,
)  # fmt: skip


FLUCTUATING = Scenario(
    table_speed=7.0, speed_amplitude=1.0, speed_frequency=2.0, t_end=4.0, initial="steady"
)


class _PythonLoop:
    """The controller without ``compiled_law``: simulate steps it from Python."""

    def __init__(self, inner: MPCController) -> None:
        self.inner = inner
        self.sample_time = inner.sample_time

    def reset(self) -> None:
        self.inner.reset()

    def step(self, t: float, y: np.ndarray, r: float) -> float:
        return self.inner.step(t, y, r)


def test_default_mpc_is_the_compiled_one() -> None:
    assert MPCOptions().solver == "compiled"
    assert MPCController(PARAMS, DRIVE).compiled_law() is not None
    assert MPCController(PARAMS, DRIVE, MPCOptions(solver="daqp")).compiled_law() is None


@pytest.mark.parametrize(
    ("estimator", "measurement", "scenario"),
    [
        ("state", NOISY, Scenario(table_speed=9.0, t_end=4.0)),
        ("output", None, FLUCTUATING),
    ],
)
def test_compiled_loop_equals_the_python_loop_bit_for_bit(
    estimator: str, measurement: Any, scenario: Scenario
) -> None:
    """The kernel's loop and simulate's Python loop stepping the same compiled law
    (noise, bias, quantization, delay; a fluctuating reference; both estimators): the
    same commands, states, events and QP statistics, bit for bit."""
    opts = MPCOptions(estimator=estimator)  # type: ignore[arg-type]
    ctl = MPCController(PARAMS, DRIVE, opts)
    twin = MPCController(PARAMS, DRIVE, opts)
    a = simulate(PARAMS, scenario, drive=DRIVE, controller=ctl, measurement=measurement)
    b = simulate(
        PARAMS, scenario, drive=DRIVE, controller=_PythonLoop(twin), measurement=measurement
    )
    assert a.status.success and b.status.success
    np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_array_equal(a.states, b.states)
    for key in ("motor_torque", "measured"):
        np.testing.assert_array_equal(a.controller_log[key], b.controller_log[key])
    assert a.counters == b.counters
    assert ctl.stats.status == twin.stats.status and ctl.stats.iterations == twin.stats.iterations
    np.testing.assert_array_equal(ctl.estimate(), twin.estimate())
    assert a.controller_stats["n_solves"] == len(a.controller_log["time"]) - 1
    assert max(ctl.stats.iterations) > 1  # the limits were active at some sample


def test_compiled_mpc_run_agrees_with_the_daqp_run() -> None:
    """ω0 = 9 rad/s from rest, default plant and MPC, 20 s (the start-up at the rate
    limit, then a steady rotation: not chaotic): the compiled run and the casadi/daqp
    run in the Python loop agree in the commands to 1e-9 of their size and in the states
    to 1e-9 of each state's range."""
    sc = Scenario(table_speed=9.0, t_end=20.0)
    ctl = MPCController(PARAMS, DRIVE)
    ref = MPCController(PARAMS, DRIVE, MPCOptions(solver="daqp"))
    a = simulate(PARAMS, sc, drive=DRIVE, controller=ctl)
    b = simulate(PARAMS, sc, drive=DRIVE, controller=ref)
    assert a.status.success and b.status.success
    ua, ub = a.controller_log["motor_torque"][:-1], b.controller_log["motor_torque"][:-1]
    np.testing.assert_allclose(ua, ub, rtol=0, atol=1e-9 * np.max(np.abs(ub)))
    assert a.states.shape == b.states.shape
    span = np.ptp(b.states, axis=1, keepdims=True)
    assert np.all(np.abs(a.states - b.states) <= 1e-9 * np.maximum(span, 1e-3))
    assert ctl.stats.n_failures == 0 and ref.stats.n_failures == 0
    # the start-up moved at the rate limit, and the QPs had constraints to add
    du = np.diff(ua, prepend=0.0)
    assert np.sum(np.abs(du) >= DRIVE.max_torque_rate * ctl.sample_time - 1.0) > 5
    assert max(ctl.stats.iterations) > 5


def test_iteration_limit_falls_back_to_the_clipped_lqr_law() -> None:
    """With one QP iteration allowed the constrained start-up cannot be solved: those
    samples are counted as failures with a status that says so, and their command is
    the LQR law at the estimate, clipped to the torque and rate limits (as the casadi
    path does when its solver fails)."""
    mpc = MPCController(PARAMS, DRIVE, MPCOptions(max_iterations=1))
    P = sampled_plant(PARAMS, DRIVE, mpc.sample_time)
    Ad, Bd = np.asarray(P.A), np.asarray(P.B)
    k_T = PARAMS.lumped().k_T
    x, u_prev, fallbacks = np.zeros(3), 0.0, 0
    for k in range(300):
        u = mpc.step(0.01 * k, np.array([k_T * x[0], x[1], x[2], x[0]]), 9.0)
        if not mpc.stats.success[-1]:
            fallbacks += 1
            assert "iteration limit" in mpc.last_status
            z = mpc.estimate()
            xs, us = mpc.targets(9.0, z[3])
            v = us - mpc.K @ (z[:3] - xs)
            v = min(max(v, -mpc.u_max), mpc.u_max)
            expected = min(max(v, u_prev - mpc.du_max), u_prev + mpc.du_max)
            assert u == pytest.approx(expected, rel=1e-12, abs=1e-9)
        u_prev = u
        x = Ad @ x + Bd @ np.array([u, PARAMS.tob_mean])
    assert fallbacks > 5 and mpc.stats.n_failures == fallbacks
    assert mpc.stats.summary()["n_failures"] == fallbacks
