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

The QR is updated, not recomputed: ``Q`` (N, N) is kept explicitly, a constraint joining
``W`` is appended with Givens rotations of ``Q'v`` (O(N²)), one leaving it is deleted
from ``R`` and the triangle restored with Givens rotations of its rows (and of ``Q``'s
columns); ``Q`` starts as the identity at every solve, so no rounding accumulates across
samples.  An iteration costs O(N²) (≈ 2·10³ flops for N = 20; recomputing the QR was
≈ 10⁴ for m = N and made a constrained start-up sample ≈ 6× dearer).  The returned point
is the exact minimum of its final working set — the same point, to rounding, as any
other exact method (daqp, the default casadi plugin, is a dual active-set method).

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
def _qr_add(V, c, m, Q, R, d):  # pragma: no cover - compiled
    """V_W = Q R with column ``V[:, c]`` appended as column m (Givens rotations, O(N²))."""
    N = Q.shape[0]
    for i in range(N):  # d = Q' v
        acc = 0.0
        for k in range(N):
            acc += Q[k, i] * V[k, c]
        d[i] = acc
    for i in range(N - 1, m, -1):  # zero d[m+1:] from the bottom, rotating Q's columns
        a, b = d[i - 1], d[i]
        if b == 0.0:
            continue
        r = math.hypot(a, b)
        cs, sn = a / r, b / r
        d[i - 1] = r
        d[i] = 0.0
        for k in range(N):
            qa, qb = Q[k, i - 1], Q[k, i]
            Q[k, i - 1] = cs * qa + sn * qb
            Q[k, i] = cs * qb - sn * qa
    for i in range(m + 1):
        R[i, m] = d[i]


@njit(**LEAF)
def _qr_remove(j, m, Q, R):  # pragma: no cover - compiled
    """V_W = Q R with column j of the m removed (Givens rotations on R's rows and Q's
    columns restore the triangle)."""
    N = Q.shape[0]
    for k in range(j, m - 1):
        for i in range(k + 2):
            R[i, k] = R[i, k + 1]
    for k in range(j, m - 1):  # R[k + 1, k] is the subdiagonal entry to remove
        a, b = R[k, k], R[k + 1, k]
        if b == 0.0:
            continue
        r = math.hypot(a, b)
        cs, sn = a / r, b / r
        R[k, k] = r
        R[k + 1, k] = 0.0
        for col in range(k + 1, m - 1):
            ra, rb = R[k, col], R[k + 1, col]
            R[k, col] = cs * ra + sn * rb
            R[k + 1, col] = cs * rb - sn * ra
        for i in range(N):
            qa, qb = Q[i, k], Q[i, k + 1]
            Q[i, k] = cs * qa + sn * qb
            Q[i, k + 1] = cs * qb - sn * qa


@njit(**LEAF)
def _eqp(
    L, V, cvec, xunc, W, side, m, lb, ub, lr, ur, Q, R, t, y, x, lam
):  # pragma: no cover - compiled
    """Minimum of the QP with the m constraints W[:m] held at their bounds (side ±1),
    given ``V_W = Q R``: x (N,) and the multipliers lam[:m] (module docstring); ``xunc``
    is the unconstrained minimum ``−H⁻¹g = −L⁻ᵀc``."""
    N = L.shape[0]
    if m == 0:
        for i in range(N):
            x[i] = xunc[i]
        return
    # t = R⁻ᵀ (b + V_W' c)
    for j in range(m):
        lo, hi = _bounds(W[j], N, lb, ub, lr, ur)
        acc = hi if side[j] > 0 else lo
        for i in range(N):
            acc += V[i, W[j]] * cvec[i]
        for k in range(j):
            acc -= R[k, j] * t[k]
        t[j] = acc / R[j, j]
    # lam = −R⁻¹ t
    for j in range(m - 1, -1, -1):
        acc = t[j]
        for k in range(j + 1, m):
            acc += R[j, k] * lam[k]  # lam[k] holds −(R⁻¹t)[k]
        lam[j] = -acc / R[j, j]
    # w = Q[:, :m] t; x = L⁻ᵀ w + xunc (back substitution with L')
    for i in range(N):
        acc = 0.0
        for j in range(m):
            acc += Q[i, j] * t[j]
        x[i] = acc
    for i in range(N - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, N):
            acc -= L[k, i] * y[k]
        y[i] = acc / L[i, i]
    for i in range(N):
        x[i] = y[i] + xunc[i]


@njit(**LEAF)
def _solve(
    L, V, g, lb, ub, lr, ur, x, max_iter, W, side, cvec, xunc, given, xw, Q, R, t, y, lam, inw
):  # pragma: no cover - compiled
    """The active-set iterations of :func:`solve_qp` on the given scratch arrays.

    ``given``: ``cvec = L⁻¹g`` and ``xunc = −L⁻ᵀcvec`` are filled in already (the MPC
    has them as fixed matrices times δx₀); else they are computed from ``g``."""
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
    if not given:
        # c = L⁻¹ g, xunc = −L⁻ᵀ c
        for i in range(N):
            s = g[i]
            for k in range(i):
                s -= L[i, k] * cvec[k]
            cvec[i] = s / L[i, i]
        for i in range(N - 1, -1, -1):
            s = -cvec[i]
            for k in range(i + 1, N):
                s -= L[k, i] * xunc[k]
            xunc[i] = s / L[i, i]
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
    for i in range(N):
        for k in range(N):
            Q[i, k] = 0.0
        Q[i, i] = 1.0
    for j in range(m):
        _qr_add(V, W[j], j, Q, R, y)
    it = 0
    while True:
        if it >= max_iter:
            return QP_MAX_ITER, it, m
        it += 1
        _eqp(L, V, cvec, xunc, W, side, m, lb, ub, lr, ur, Q, R, t, y, xw, lam)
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
            _qr_remove(worst, m, Q, R)
            for j in range(worst, m - 1):
                W[j] = W[j + 1]
                side[j] = side[j + 1]
            m -= 1
            continue
        if m >= N:  # no room: a blocking row would be dependent (rounding); give up
            return QP_MAX_ITER, it, m
        for i in range(N):
            x[i] += alpha * (xw[i] - x[i])
        _qr_add(V, block, m, Q, R, y)
        W[m] = block
        side[m] = bside
        inw[block] = bside
        m += 1


@njit(**INTERNAL)
def qp_scratch(N):  # pragma: no cover - compiled
    """Scratch of :func:`solve_qp` for N moves: W, side (2N,) int; cvec, xunc, xw (N,);
    Q, R (N, N); t, y (N,); lam (2N,); inw (2N,) int."""
    return (
        np.empty(2 * N, np.int64), np.empty(2 * N, np.int64), np.empty(N), np.empty(N),
        np.empty(N), np.empty((N, N)), np.empty((N, N)), np.empty(N), np.empty(N),
        np.empty(2 * N), np.empty(2 * N, np.int64),
    )  # fmt: skip


@njit(**JIT)
def solve_qp(L, V, g, lb, ub, lr, ur, x, max_iter):  # pragma: no cover - compiled
    """Solve the QP of the module docstring; ``x`` (N,) holds the warm start on entry
    and the solution on return.  ``L``, ``V`` from :func:`qp_factor`.

    Returns ``(status, iterations, n_active)``, status one of :data:`QP_OPTIMAL`,
    :data:`QP_MAX_ITER` (``x`` is then the last feasible iterate), :data:`QP_INFEASIBLE`.
    """
    W, side, cvec, xunc, xw, Q, R, t, y, lam, inw = qp_scratch(L.shape[0])
    return _solve(
        L, V, g, lb, ub, lr, ur, x, max_iter, W, side, cvec, xunc, False, xw, Q, R, t, y,
        lam, inw,
    )  # fmt: skip
