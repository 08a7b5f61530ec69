"""A primal active-set solver for the MPC's condensed QP, compiled with the kernel.

The problem (``N`` moves ``x``, deviations from the target torque, N·m)::

    min ½ x' H x + g' x
    s.t. lb_i ≤ x_i ≤ ub_i                     (torque limits)          i = 0 … N−1
         lr_i ≤ x_i − x_{i−1} ≤ ur_i           (rate limits, x_{−1} = 0) i = 0 … N−1

with ``H`` symmetric positive definite and fixed for a configuration.  Constraint
``c`` (0 ≤ c < 2N) is the bound on ``x_c`` for c < N and the rate row ``c − N``
otherwise; its row ``a_c`` is a unit vector or a difference of two.

Method (Nocedal & Wright, *Numerical Optimization*, 2nd ed., Algorithm 16.3, in the
range-space form of Goldfarb & Idnani): with the Cholesky factor ``H = L L'`` and
``y = L' x`` the objective is ``½ ‖y + c‖²`` (``c = L⁻¹ g``) and a row ``a`` becomes
``v = L⁻¹ a`` (the columns of ``V``, computed once).  For a working set ``W`` of
``m`` constraints held at one of their bounds ``b``, the equality-constrained minimum is
the projection of ``−c`` on ``{V_W' y = b}``: with the thin QR ``V_W = Q R``,
``t = R⁻ᵀ (b + V_W' c)``, ``y = −c + Q t``, ``x = L⁻ᵀ y`` and the multipliers
``λ = −R⁻¹ t`` of ``H x + g + A_W' λ = 0``.  From a feasible point each iteration either
moves to that minimum (when it is feasible; then a constraint whose multiplier has
the wrong sign — λ < 0 at an upper bound, λ > 0 at a lower one — leaves ``W``, or the
point is optimal) or stops at the first constraint in the way, which joins ``W``.  A
blocking row is never in the span of ``W``'s rows (the step lies in their null space
and it has ``a' p ≠ 0``), so ``V_W`` keeps full column rank.

The QR is recomputed from scratch (Householder) in every iteration: with N = 20 that
is ≈ 10⁴ flops, a few microseconds, and the returned point is the exact minimum of
its final working set — the same point, to rounding, as any other exact method
(daqp, the default casadi plugin, is a dual active-set method).

The feasible start comes from the warm start (the previous solution, shifted) by one
forward pass: ``x_i`` clipped to its bound and to ``x_{i−1}`` ± the rate bound, and
the constraints the clip (or a guess within the tolerance of a bound) lands on form the
starting ``W`` — one row per index ``i`` with its unit entry at ``i``, hence
independent.  The pass always succeeds when ``lb ≤ ub``, ``lr ≤ ur`` and the rate
bounds of row 0 overlap ``[lb_0, ub_0]``, as the MPC's do; otherwise it returns
:data:`QP_INFEASIBLE`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .jit import INTERNAL, JIT, LEAF

__all__ = [
    "QP_INFEASIBLE",
    "QP_MAX_ITER",
    "QP_OPTIMAL",
    "QP_STATUS_TEXT",
    "qp_factor",
    "solve_qp",
]

QP_OPTIMAL = 0
QP_MAX_ITER = 1
QP_INFEASIBLE = 2
QP_STATUS_TEXT = {
    QP_OPTIMAL: "SOLVER_RET_SUCCESS (optimal)",
    QP_MAX_ITER: "SOLVER_RET_LIMITED (iteration limit: the LQR law clipped to the limits was "
    "applied; raise max_iterations)",
    QP_INFEASIBLE: "SOLVER_RET_INFEASIBLE (no feasible start: bounds cross or are NaN; the "
    "LQR law clipped to the limits was applied)",
}
"""Text of the status codes of :func:`solve_qp` (what ``MPCStats.status`` records), led by
casadi's unified return status as the casadi solvers' are."""

_TOL_PRIMAL = 1e-11
"""Feasibility tolerance relative to the largest bound (N·m)."""
_TOL_DUAL = 1e-11
"""Multiplier sign tolerance relative to the largest multiplier of the working set."""


def qp_factor(H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``L`` (N, N), the Cholesky factor of ``H``, and ``V = L⁻¹ A'`` (N, 2N), the
    constraint rows in the scaled coordinates (module docstring).  Python, once per
    configuration."""
    import scipy.linalg

    N = H.shape[0]
    L = np.linalg.cholesky(H)
    A = np.vstack([np.eye(N), np.eye(N) - np.eye(N, k=-1)])
    V = scipy.linalg.solve_triangular(L, A.T, lower=True)
    return np.ascontiguousarray(L), np.ascontiguousarray(V)


@njit(inline="always", **LEAF)
def _row_dot(c, x, N):  # pragma: no cover - compiled
    """a_c' x."""
    if c < N:
        return x[c]
    i = c - N
    if i == 0:
        return x[0]
    return x[i] - x[i - 1]


@njit(**LEAF)
def _bounds(c, N, lb, ub, lr, ur):  # pragma: no cover - compiled
    """(lower, upper) bound of constraint c."""
    if c < N:
        return lb[c], ub[c]
    return lr[c - N], ur[c - N]


@njit(**LEAF)
def _eqp(
    L, V, cvec, W, side, m, lb, ub, lr, ur, Qr, tau, t, y, x, lam
):  # pragma: no cover - compiled
    """Minimum of the QP with the m constraints W[:m] held at their bounds (side ±1):
    x (N,) and the multipliers lam[:m] (see the module docstring)."""
    N = L.shape[0]
    # V_W into Qr (N, m), column j the scaled row of constraint W[j]
    for j in range(m):
        for i in range(N):
            Qr[i, j] = V[i, W[j]]
    # t = b + V_W' c (before the QR overwrites V_W)
    for j in range(m):
        lo, hi = _bounds(W[j], N, lb, ub, lr, ur)
        b = hi if side[j] > 0 else lo
        acc = 0.0
        for i in range(N):
            acc += Qr[i, j] * cvec[i]
        t[j] = b + acc
    # Householder QR in place: R in the upper triangle, the reflectors below it
    for j in range(m):
        norm = 0.0
        for i in range(j, N):
            norm += Qr[i, j] * Qr[i, j]
        norm = math.sqrt(norm)
        alpha = -norm if Qr[j, j] >= 0.0 else norm
        v0 = Qr[j, j] - alpha
        # reflector v = [v0, Qr[j+1:, j]], H = I − τ v v'
        vnorm2 = v0 * v0
        for i in range(j + 1, N):
            vnorm2 += Qr[i, j] * Qr[i, j]
        tau[j] = 0.0 if vnorm2 == 0.0 else 2.0 / vnorm2
        for k in range(j + 1, m):
            s = v0 * Qr[j, k]
            for i in range(j + 1, N):
                s += Qr[i, j] * Qr[i, k]
            s *= tau[j]
            Qr[j, k] -= s * v0
            for i in range(j + 1, N):
                Qr[i, k] -= s * Qr[i, j]
        Qr[j, j] = alpha
        y[j] = v0  # the reflector's first entry (Qr[j, j] now holds R's diagonal)
    v0s = y  # y[:m] holds the reflectors' first entries until y is formed below
    # t ← R⁻ᵀ t (forward substitution)
    for j in range(m):
        s = t[j]
        for k in range(j):
            s -= Qr[k, j] * t[k]
        t[j] = s / Qr[j, j]
    # lam = −R⁻¹ t (back substitution)
    for j in range(m - 1, -1, -1):
        s = t[j]
        for k in range(j + 1, m):
            s -= Qr[j, k] * lam[k]
        lam[j] = s / Qr[j, j]
    for j in range(m):
        lam[j] = -lam[j]
    # w = Q [t; 0] = H_0 H_1 … H_{m−1} [t; 0], into x
    for i in range(N):
        x[i] = t[i] if i < m else 0.0
    for j in range(m - 1, -1, -1):
        v0 = v0s[j]
        s = v0 * x[j]
        for i in range(j + 1, N):
            s += Qr[i, j] * x[i]
        s *= tau[j]
        x[j] -= s * v0
        for i in range(j + 1, N):
            x[i] -= s * Qr[i, j]
    # y = −c + w; x = L⁻ᵀ y (back substitution with L')
    for i in range(N):
        y[i] = x[i] - cvec[i]
    for i in range(N - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, N):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@njit(**LEAF)
def _solve(
    L, V, g, lb, ub, lr, ur, x, max_iter, W, side, cvec, xw, Qr, tau, t, y, lam, inw
):  # pragma: no cover - compiled
    """The active-set iterations of :func:`solve_qp` on the given scratch arrays."""
    N = L.shape[0]
    nc = 2 * N
    scale = 1.0
    for i in range(N):
        for v in (lb[i], ub[i], lr[i], ur[i]):
            if math.isfinite(v):
                scale = max(scale, abs(v))
            elif v != v:
                return QP_INFEASIBLE, 0, 0
    tol = _TOL_PRIMAL * scale
    # c = L⁻¹ g
    for i in range(N):
        s = g[i]
        for k in range(i):
            s -= L[i, k] * cvec[k]
        cvec[i] = s / L[i, i]
    for c in range(nc):
        inw[c] = 0
    # feasible start from the guess in x, forward pass; W = the bounds it lands on
    m = 0
    prev = 0.0
    for i in range(N):
        lo_b, hi_b = lb[i], ub[i]
        lo_r, hi_r = lr[i] + prev, ur[i] + prev
        lo = max(lo_b, lo_r)
        hi = min(hi_b, hi_r)
        if not lo <= hi + tol:
            return QP_INFEASIBLE, 0, 0
        v = x[i]
        if not v > lo + tol:  # (a NaN guess starts on the lower bound)
            v = lo
            c = i if lo_b >= lo_r else N + i
            sd = -1
        elif v >= hi - tol:
            v = hi
            c = i if hi_b <= hi_r else N + i
            sd = 1
        else:
            c = -1
            sd = 0
        if c >= 0:
            W[m] = c
            side[m] = sd
            inw[c] = sd
            m += 1
        x[i] = v
        prev = v
    it = 0
    while True:
        if it >= max_iter:
            return QP_MAX_ITER, it, m
        it += 1
        _eqp(L, V, cvec, W, side, m, lb, ub, lr, ur, Qr, tau, t, y, xw, lam)
        # the first constraint outside W on the way from x to xw
        alpha = 1.0
        block = -1
        bside = 0
        for c in range(nc):
            if inw[c] != 0:
                continue
            lo, hi = _bounds(c, N, lb, ub, lr, ur)
            sw = _row_dot(c, xw, N)
            if sw >= lo - tol and sw <= hi + tol:
                continue
            s0 = _row_dot(c, x, N)
            ds = sw - s0
            if sw < lo - tol:
                a = (lo - s0) / ds if ds < 0.0 else 0.0
                sd = -1
            else:
                a = (hi - s0) / ds if ds > 0.0 else 0.0
                sd = 1
            a = min(max(a, 0.0), 1.0)
            if a < alpha or block < 0:
                alpha = a
                block = c
                bside = sd
        if block < 0:
            for i in range(N):
                x[i] = xw[i]
            # optimal unless a multiplier has the wrong sign
            lam_max = 0.0
            for j in range(m):
                lam_max = max(lam_max, abs(lam[j]))
            worst = -1
            worst_val = -_TOL_DUAL * lam_max
            for j in range(m):
                val = side[j] * lam[j]  # ≥ 0 at the optimum
                if val < worst_val:
                    worst_val = val
                    worst = j
            if worst < 0:
                return QP_OPTIMAL, it, m
            inw[W[worst]] = 0
            for j in range(worst, m - 1):
                W[j] = W[j + 1]
                side[j] = side[j + 1]
            m -= 1
            continue
        if m >= N:  # no room: a blocking row would be dependent (rounding); give up
            return QP_MAX_ITER, it, m
        for i in range(N):
            x[i] += alpha * (xw[i] - x[i])
        W[m] = block
        side[m] = bside
        inw[block] = bside
        m += 1


@njit(**INTERNAL)
def qp_scratch(N):  # pragma: no cover - compiled
    """Scratch of :func:`solve_qp` for N moves: W, side (2N,) int; cvec, xw (N,);
    Qr (N, N); tau, t, y (N,); lam (2N,); inw (2N,) int."""
    return (
        np.empty(2 * N, np.int64), np.empty(2 * N, np.int64), np.empty(N), np.empty(N),
        np.empty((N, N)), np.empty(N), np.empty(N), np.empty(N), np.empty(2 * N),
        np.empty(2 * N, np.int64),
    )  # fmt: skip


@njit(**JIT)
def solve_qp(L, V, g, lb, ub, lr, ur, x, max_iter):  # pragma: no cover - compiled
    """Solve the QP of the module docstring; ``x`` (N,) holds the warm start on entry
    and the solution on return.  ``L``, ``V`` from :func:`qp_factor`.

    Returns ``(status, iterations, n_active)``, status one of :data:`QP_OPTIMAL`,
    :data:`QP_MAX_ITER` (``x`` is then the last feasible iterate), :data:`QP_INFEASIBLE`.
    """
    W, side, cvec, xw, Qr, tau, t, y, lam, inw = qp_scratch(L.shape[0])
    return _solve(L, V, g, lb, ub, lr, ur, x, max_iter, W, side, cvec, xw, Qr, tau, t, y, lam, inw)
