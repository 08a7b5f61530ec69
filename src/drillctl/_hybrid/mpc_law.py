"""The MPC law inside the kernel: one sample of :class:`~drillctl.controllers.MPCController`
(``solver = "compiled"``) and its sampled-data loop.

:func:`mpc_sample` is the controller's sample — disturbance estimate (the steady-state
Kalman predictor–corrector on ``[θ, ω_d, ω, d]``), targets at ``(r, d̂)``, the condensed
QP solved by :func:`~drillctl._hybrid.qp.solve_qp` from the shifted previous solution,
the LQR law clipped to the limits when the QP fails, and the final clip to both
limits — the arithmetic of ``MPCController.step`` with casadi's QP replaced.  It is
called from Python by :func:`mpc_step` (the controller's ``step``, so a Python loop
with an observer runs the same law) and per sample by :func:`run_mpc_law`, the closed
loop of :func:`~drillctl._hybrid.linear_law.run_linear_law` with this law in place of
the linear one: the two give the same commands bit for bit.

The law is a tuple of arrays built once by the controller (``MPCController.compiled_law``)::

    law = (Az (4, 4), Bz (4,), Cz (m, 4), Lk (4, m), Pz (3, m), target_r (4,), target_d (4,),
           F (N, 3), K (3,), L (N, N), V (N, 2N), L⁻¹F (N, 3), −H⁻¹F (N, 3), par (4,))

with ``par = [u_max, du_max T, max_iter, first measurement row]``; the QP's gradient is
``g = F δx₀``, so its scaled form ``c = L⁻¹g`` and unconstrained minimum ``−H⁻¹g`` are the
fixed matrices ``L⁻¹F``, ``−H⁻¹F`` times δx₀ (no triangular solve per sample); its state
``(z (4,), U (N,), sc (2,))``: the estimate, the previous solution (absolute torques) and
``[previous command, started]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..codes import ST_RUNNING
from ..dynamics import P_KT
from .handlers import grow_event_log
from .jit import INTERNAL, JIT, LEAF
from .layout import WI_FVALID, WI_NEV, WI_STATUS, WS_U
from .linear_law import measure, reference_speed
from .loop import integrate, new_scratch
from .qp import QP_OPTIMAL, _solve, qp_scratch


@njit(**INTERNAL)
def mpc_scratch(N, m):  # pragma: no cover - compiled
    """Work arrays of :func:`mpc_sample`: zp, s (4,), dx0 (3,), ymeas (m,), g, lb, ub,
    lr, ur, x (N,), then the QP's (:func:`~drillctl._hybrid.qp.qp_scratch`)."""
    return (
        np.empty(4), np.empty(4), np.empty(3), np.empty(m), np.empty(N), np.empty(N),
        np.empty(N), np.empty(N), np.empty(N), np.empty(N), qp_scratch(N),
    )  # fmt: skip


@njit(**LEAF)
def mpc_sample(law, z, U, sc, y, r, work):  # pragma: no cover - compiled
    """One sample of the MPC (module docstring); returns ``(u, status, iterations)``."""
    Az, Bz, Cz, Lk, Pz, tr, td, F, K, L, V, CF, XF, par = law
    zp, s, dx0, ymeas, g, lb, ub, lr, ur, x, qs = work
    W, side, cvec, xunc, xw, Q, R, t, yq, lam, inw = qs
    N = U.shape[0]
    nm = ymeas.shape[0]
    u_max = par[0]
    du = par[1]
    max_iter = int(par[2])
    row0 = int(par[3])
    for i in range(nm):
        ymeas[i] = y[row0 + i]
    u_prev = sc[0]
    if sc[1] == 0.0:
        # first sample: the states from the measurements (least squares), d = 0
        for i in range(3):
            acc = 0.0
            for j in range(nm):
                acc += Pz[i, j] * ymeas[j]
            z[i] = acc
        z[3] = 0.0
        sc[1] = 1.0
    else:
        # x̂⁻ = Az x̂ + Bz u;  x̂ = x̂⁻ + Lk (y − Cz x̂⁻)
        for i in range(4):
            acc = 0.0
            for j in range(4):
                acc += Az[i, j] * z[j]
            zp[i] = acc + Bz[i] * u_prev
        for i in range(4):
            z[i] = zp[i]
        for j in range(nm):
            acc = 0.0
            for i in range(4):
                acc += Cz[j, i] * zp[i]
            innov = ymeas[j] - acc
            for i in range(4):
                z[i] += Lk[i, j] * innov
    # targets (x_s, u_s) = s[:3], s[3] at (r, d̂)
    for i in range(4):
        s[i] = tr[i] * r + td[i] * z[3]
    us = s[3]
    for i in range(3):
        dx0[i] = z[i] - s[i]
    for i in range(N):
        g[i] = F[i, 0] * dx0[0] + F[i, 1] * dx0[1] + F[i, 2] * dx0[2]
        cvec[i] = CF[i, 0] * dx0[0] + CF[i, 1] * dx0[1] + CF[i, 2] * dx0[2]
        xunc[i] = XF[i, 0] * dx0[0] + XF[i, 1] * dx0[1] + XF[i, 2] * dx0[2]
        lb[i] = -u_max - us
        ub[i] = u_max - us
        lr[i] = -du
        ur[i] = du
    du_prev = u_prev - us
    lr[0] = du_prev - du
    ur[0] = du_prev + du
    # the shifted previous solution (deviations at the current target) as warm start
    for i in range(N - 1):
        x[i] = U[i + 1] - us
    x[N - 1] = U[N - 1] - us
    status, it, _ = _solve(L, V, g, lb, ub, lr, ur, x, max_iter, W, side, cvec, xunc, True,
                           xw, Q, R, t, yq, lam, inw)  # fmt: skip
    if status == QP_OPTIMAL:
        for i in range(N):
            U[i] = x[i] + us
        u = U[0]
    else:
        u = us - (K[0] * dx0[0] + K[1] * dx0[1] + K[2] * dx0[2])
        for i in range(N):
            U[i] = u
    # the QP holds both limits; the clip removes round-off (and clips the fallback)
    u = min(max(u, -u_max), u_max)
    u = min(max(u, u_prev - du), u_prev + du)
    sc[0] = u
    return u, status, it


@njit(**JIT)
def new_mpc_work(N, m):  # pragma: no cover - compiled
    """The work arrays of :func:`mpc_step` (allocated once per controller)."""
    return mpc_scratch(N, m)


@njit(**JIT)
def mpc_step(law, z, U, sc, y, r, work):  # pragma: no cover - compiled
    """:func:`mpc_sample` called from Python (``MPCController.step``)."""
    return mpc_sample(law, z, U, sc, y, r, work)


@njit(nogil=True, **JIT)
def run_mpc_law(
    y,
    f,
    ws,
    wi,
    p,
    opt,
    atol,
    rtolv,
    out_t,
    out_y,
    out_mode,
    out_u,
    ev,
    t_samples,
    law,
    z,
    U,
    sc,
    noise,
    bias,
    quant,
    delay,
    meas_hist,
    u_log,
    status_log,
    iter_log,
    pipe,
    bit,
    out_bit,
):  # pragma: no cover - compiled
    """Sampled-data loop of the MPC inside the kernel.

    As :func:`~drillctl._hybrid.linear_law.run_linear_law` (measurements, delay, the
    held-torque segments), with :func:`mpc_sample` as the law: ``y`` of the controller
    is ``[τ_s, ω_d]`` measured (delayed) and the true bit speed and twist, exactly
    as the Python loop of ``simulate`` builds it.  ``z``, ``U``, ``sc`` are the law's
    state (updated in place); each sample's command, QP status and iteration count go
    to ``u_log``, ``status_log``, ``iter_log``.
    """
    N = U.shape[0]
    nm = law[2].shape[0]
    work = mpc_scratch(N, nm)
    w = np.empty(4)
    n = t_samples.shape[0]
    K, Fd, y_new, y_old, ytmp, dy, before, gsub = new_scratch(y.shape[0])  # once for all
    kT = p[P_KT]
    i_top = 4 if pipe is None else 8  # the node below the top element: φ, or ψ_1
    for k in range(n - 1):
        tk = t_samples[k]
        meas_hist[k, 0] = measure(kT * (y[6] - y[i_top]), bias[0], noise[k, 0], quant[0])
        meas_hist[k, 1] = measure(y[7], bias[1], noise[k, 1], quant[1])
        kd = max(k - delay, 0)
        w[0] = meas_hist[kd, 0]
        w[1] = meas_hist[kd, 1]
        w[2] = y[5]
        w[3] = y[6] - y[4]
        uu, status, it = mpc_sample(law, z, U, sc, w, reference_speed(tk, p), work)
        u_log[k] = uu
        status_log[k] = status
        iter_log[k] = it
        if ws[WS_U] != uu:
            ws[WS_U] = uu
            wi[WI_FVALID] = 0
        # the held-torque segment, as loop.advance runs it
        while not integrate(
            y, f, ws, wi, p, opt, atol, rtolv, out_t, out_y, out_mode, out_u, ev,
            t_samples[k + 1], K, Fd, y_new, y_old, ytmp, dy, before, gsub, pipe, bit, out_bit,
        ):  # fmt: skip
            ev = grow_event_log(ev, wi[WI_NEV])
        if wi[WI_STATUS] != ST_RUNNING:
            break
    return ev
