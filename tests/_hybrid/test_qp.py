"""The compiled active-set QP solver (``drillctl._hybrid.qp``) against daqp and the KKT
conditions, on QPs of the MPC's shape (condensed Hessian, torque and rate bounds)."""

from __future__ import annotations

import numpy as np
import pytest

from drillctl._hybrid.qp import QP_INFEASIBLE, QP_MAX_ITER, QP_OPTIMAL, qp_factor, solve_qp
from drillctl.controllers import MPCController, MPCOptions, sampled_plant
from drillctl.parameters import DrillstringParameters, DriveParameters

PARAMS = DrillstringParameters()
DRIVE = DriveParameters()


def _daqp(H: np.ndarray, Acon: np.ndarray):  # type: ignore[no-untyped-def]
    import casadi as ca

    return ca.conic(
        "daqp_ref", "daqp", {"h": ca.DM(H).sparsity(), "a": ca.DM(Acon).sparsity()},
        {"error_on_fail": False},
    )  # fmt: skip


def _kkt_residuals(H, g, A, lo, hi, x):  # type: ignore[no-untyped-def]
    """Primal violation and the stationarity residual with the best sign-feasible
    multipliers on the constraints x touches (to ~1e-9 of the bound scale)."""
    s = A @ x
    scale = max(1.0, np.max(np.abs(np.concatenate([lo, hi]))))
    viol = max(0.0, float(np.max(lo - s)), float(np.max(s - hi)))
    grad = H @ x + g
    at_lo = s <= lo + 1e-9 * scale
    at_hi = s >= hi - 1e-9 * scale
    act = at_lo | at_hi
    if not act.any():
        return viol, float(np.max(np.abs(grad))), 0.0
    lam = np.linalg.lstsq(A[act].T, -grad, rcond=None)[0]  # H x + g + A_act' λ = 0
    stat = float(np.max(np.abs(grad + A[act].T @ lam)))
    sign = np.where(at_hi[act], 1.0, -1.0)  # λ ≥ 0 at an upper bound, ≤ 0 at a lower one
    return viol, stat, float(max(0.0, -np.min(sign * lam)))


@pytest.mark.parametrize(("horizon", "move_block"), [(20, 10), (12, 1)])
def test_random_qps_of_the_mpc_shape_equal_daqp(horizon: int, move_block: int) -> None:
    """200 random feasible QPs with the MPC's Hessian, gradients large enough to push
    against the limits, any target torque and previous command inside the limits: the
    solution is daqp's to 1e-9 of its size, satisfies the KKT conditions itself, and
    most problems have active constraints (several of both kinds)."""
    mpc = MPCController(PARAMS, DRIVE, MPCOptions(horizon=horizon, move_block=move_block))
    H, F, N = mpc._H, mpc._F, horizon
    Acon = mpc._Acon
    A = np.vstack([np.eye(N), Acon])
    L, V = qp_factor(H)
    daqp = _daqp(H, Acon)
    rng = np.random.default_rng(11)
    n_box = n_rate = 0
    for _ in range(200):
        g = F @ rng.normal(0.0, [3.0, 5.0, 5.0]) * rng.uniform(0.1, 30.0)
        us = rng.normal(0.0, 0.5 * mpc.u_max)
        u_prev = rng.uniform(-mpc.u_max, mpc.u_max)
        lb, ub = np.full(N, -mpc.u_max - us), np.full(N, mpc.u_max - us)
        lr, ur = np.full(N, -mpc.du_max), np.full(N, mpc.du_max)
        lr[0], ur[0] = u_prev - us - mpc.du_max, u_prev - us + mpc.du_max
        ref = np.asarray(daqp(h=H, g=g, a=Acon, lbx=lb, ubx=ub, lba=lr, uba=ur)["x"]).ravel()
        x = rng.normal(0.0, 1e3, N)  # any warm start, feasible or not
        status, _, _ = solve_qp(L, V, g, lb, ub, lr, ur, x, 500)
        assert status == QP_OPTIMAL
        size = max(1.0, float(np.max(np.abs(ref))))
        np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * size)
        viol, stat, dual = _kkt_residuals(H, g, A, np.r_[lb, lr], np.r_[ub, ur], x)
        assert viol <= 1e-10 * mpc.u_max
        assert stat <= 1e-9 * max(1.0, float(np.max(np.abs(g))))
        assert dual <= 1e-9 * max(1.0, float(np.max(np.abs(g))))
        scale = 1e-9 * mpc.u_max
        n_box += int(np.any((x <= lb + scale) | (x >= ub - scale)))
        d = Acon @ x
        n_rate += int(np.any((d <= lr + scale) | (d >= ur - scale)))
    assert n_box > 20 and n_rate > 20


def test_the_mpc_qps_along_a_trajectory_equal_daqp() -> None:
    """The QPs the daqp MPC solves in closed loop with its own prediction model, from rest
    against the mean bit torque (limits active for the first seconds): solved again by
    the compiled solver from the same warm start, the same moves to 1e-9."""
    mpc = MPCController(PARAMS, DRIVE, MPCOptions(solver="daqp"))
    L, V = qp_factor(mpc._H)
    P = sampled_plant(PARAMS, DRIVE, mpc.sample_time)
    Ad, Bd = np.asarray(P.A), np.asarray(P.B)
    k_T = PARAMS.lumped().k_T
    x = np.zeros(3)
    n_active = 0
    for k in range(400):
        u = mpc.step(0.01 * k, np.array([k_T * x[0], x[1], x[2], x[0]]), 9.0)
        q, sol = mpc._qp_in, mpc._qp_out
        xq = q["x0"].copy()
        status, _, m = solve_qp(L, V, q["g"], q["lbx"], q["ubx"], q["lba"], q["uba"], xq, 500)
        assert status == QP_OPTIMAL
        np.testing.assert_allclose(
            xq, sol["x"], rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(sol["x"]))))
        )
        n_active += m > 0
        x = Ad @ x + Bd @ np.array([u, PARAMS.tob_mean])
    assert n_active > 50  # the start-up is constrained


def test_iteration_limit_and_infeasible_bounds_are_reported() -> None:
    """A problem that needs many constraints gets QP_MAX_ITER with one iteration (and
    its point stays feasible); crossed bounds get QP_INFEASIBLE."""
    mpc = MPCController(PARAMS, DRIVE)
    N = mpc.options.horizon
    L, V = qp_factor(mpc._H)
    g = mpc._F @ np.array([5.0, -9.0, -9.0]) * 30.0
    lb, ub = np.full(N, -mpc.u_max), np.full(N, mpc.u_max)
    lr, ur = np.full(N, -mpc.du_max), np.full(N, mpc.du_max)
    x = np.zeros(N)
    status, iterations, _ = solve_qp(L, V, g, lb, ub, lr, ur, x, 1)
    assert (status, iterations) == (QP_MAX_ITER, 1)
    assert np.all((x >= lb) & (x <= ub))
    assert np.all(np.abs(np.diff(x, prepend=0.0)) <= mpc.du_max * (1 + 1e-12))
    status, _, _ = solve_qp(L, V, g, lb, ub, lr, ur, np.zeros(N), 500)
    assert status == QP_OPTIMAL
    lr[0], ur[0] = 3 * mpc.u_max, 3 * mpc.u_max + mpc.du_max  # move 0 beyond the limit
    assert solve_qp(L, V, g, lb, ub, lr, ur, np.zeros(N), 500)[0] == QP_INFEASIBLE
    lr[0], ur[0] = -mpc.du_max, mpc.du_max
    lb[3] = np.nan
    assert solve_qp(L, V, g, lb, ub, lr, ur, np.zeros(N), 500)[0] == QP_INFEASIBLE
