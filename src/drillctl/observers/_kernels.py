"""Compiled one-sample map of the "angle" bit-torque law (the EKF's hot path).

Same equations and the same RK4 arithmetic as :meth:`TorsionalModel.propagate`
(the NumPy reference, also used by the UKF), plus the Jacobian of the RK4 map by
the chain rule through the stages and the trapezoid noise covariance.  Kept in one
self-contained file: numba's on-disk cache is keyed by this file only.

State order: twist, bit speed, drive speed, bit angle, T0, Tf.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

N_ANGLE = 6


@njit(cache=True)
def _f(x, torque, driven, J, kT, cv, Jd, cd, n, out):  # pragma: no cover - compiled
    pipe = kT * x[0]
    out[0] = x[2] - x[1]
    out[1] = (pipe - cv * x[1] - (x[4] + x[5] * math.sin(n * x[3]))) / J
    out[2] = (torque - pipe - cd * x[2]) / Jd if driven else 0.0
    out[3] = x[1]
    out[4] = 0.0
    out[5] = 0.0


@njit(cache=True)
def _jac(x, driven, J, kT, cv, Jd, cd, n, A):  # pragma: no cover - compiled
    A[:, :] = 0.0
    A[0, 1] = -1.0
    A[0, 2] = 1.0
    A[1, 0] = kT / J
    A[1, 1] = -cv / J
    A[1, 3] = -x[5] * n * math.cos(n * x[3]) / J
    A[1, 4] = -1.0 / J
    A[1, 5] = -math.sin(n * x[3]) / J
    if driven:
        A[2, 0] = -kT / Jd
        A[2, 2] = -cd / Jd
    A[3, 1] = 1.0


@njit(cache=True)
def angle_step(x0, torque, driven, dt, m, J, kT, cv, Jd, cd, n, qc):  # pragma: no cover
    """RK4 map over ``dt`` in ``m`` steps: returns (x_next (6,), F (6, 6), Qd (6, 6))."""
    N = N_ANGLE
    h = dt / m
    x = x0.copy()
    Phi = np.eye(N)
    k1, k2, k3, k4 = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
    xs = np.empty(N)
    A = np.empty((N, N))
    D1, D2, D3, D4 = np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N))
    M = np.empty((N, N))
    for _ in range(m):
        _f(x, torque, driven, J, kT, cv, Jd, cd, n, k1)
        _jac(x, driven, J, kT, cv, Jd, cd, n, D1)
        for i in range(N):
            xs[i] = x[i] + 0.5 * h * k1[i]
        _f(xs, torque, driven, J, kT, cv, Jd, cd, n, k2)
        _jac(xs, driven, J, kT, cv, Jd, cd, n, A)
        for i in range(N):  # D2 = A (I + h/2 D1)
            for j in range(N):
                s = A[i, j]
                for k in range(N):
                    s += A[i, k] * 0.5 * h * D1[k, j]
                D2[i, j] = s
        for i in range(N):
            xs[i] = x[i] + 0.5 * h * k2[i]
        _f(xs, torque, driven, J, kT, cv, Jd, cd, n, k3)
        _jac(xs, driven, J, kT, cv, Jd, cd, n, A)
        for i in range(N):
            for j in range(N):
                s = A[i, j]
                for k in range(N):
                    s += A[i, k] * 0.5 * h * D2[k, j]
                D3[i, j] = s
        for i in range(N):
            xs[i] = x[i] + h * k3[i]
        _f(xs, torque, driven, J, kT, cv, Jd, cd, n, k4)
        _jac(xs, driven, J, kT, cv, Jd, cd, n, A)
        for i in range(N):
            for j in range(N):
                s = A[i, j]
                for k in range(N):
                    s += A[i, k] * h * D3[k, j]
                D4[i, j] = s
        for i in range(N):
            x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(N):  # M = I + h/6 (D1 + 2 D2 + 2 D3 + D4)
            for j in range(N):
                M[i, j] = (h / 6.0) * (D1[i, j] + 2.0 * D2[i, j] + 2.0 * D3[i, j] + D4[i, j])
            M[i, i] += 1.0
        Phi = M @ Phi
    Qd = np.empty((N, N))
    for i in range(N):
        for j in range(N):
            s = 0.0
            for k in range(N):
                s += Phi[i, k] * qc[k] * Phi[j, k]
            Qd[i, j] = 0.5 * dt * s
        Qd[i, i] += 0.5 * dt * qc[i]
    return x, Phi, Qd


@njit(cache=True)
def _mul(A, B, transpose_b):  # pragma: no cover - compiled
    """A @ B, or A @ Bᵀ, by plain loops: for these sizes cheaper than a BLAS call."""
    n, p = A.shape
    m = B.shape[0] if transpose_b else B.shape[1]
    C = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(p):
                acc += A[i, k] * (B[j, k] if transpose_b else B[k, j])
            C[i, j] = acc
    return C


@njit(cache=True)
def joseph_update(x, P, H, R, y):  # pragma: no cover - compiled
    """Kalman update with a 1×1 or 2×2 innovation covariance, Joseph form.

    x (n,), P (n, n), H (m, n), R (m, m), innovation y (m,), m ≤ 2.  Returns
    ``(x_post, P_post, S, SI, K)`` with S = H P Hᵀ + R, K = P Hᵀ S⁻¹,
    P_post = (I − K H) P (I − K H)ᵀ + K R Kᵀ, symmetrised.
    """
    n = x.shape[0]
    m = H.shape[0]
    PHT = _mul(P, H, True)
    S = _mul(H, PHT, False) + R
    SI = np.empty((m, m))
    if m == 1:
        SI[0, 0] = 1.0 / S[0, 0]
    else:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        SI[0, 0] = S[1, 1] / det
        SI[0, 1] = -S[0, 1] / det
        SI[1, 0] = -S[1, 0] / det
        SI[1, 1] = S[0, 0] / det
    K = _mul(PHT, SI, False)
    x_post = x + _mul(K, y.reshape((m, 1)), False)[:, 0]
    A = np.eye(n) - _mul(K, H, False)
    Pj = _mul(_mul(A, P, False), A, True) + _mul(_mul(K, R, False), K, True)
    return x_post, 0.5 * (Pj + Pj.T), S, SI, K


# --------------------------------------------------------------------------------------------
# Batch filtering and smoothing over a recorded block (drillctl.observers.smoother).
#
# One call runs the forward Kalman filter over samples [a, b) of a record and keeps what the
# Rauch–Tung–Striebel backward pass needs (prior, posterior and the Jacobian of each step);
# the backward pass is a second call.  Measurement components are skipped when nan and
# rejected (flagged) when their standardised innovation exceeds ``gate``, at most
# ``max_reject`` samples in a row per channel (a longer run means the model, not the sensor,
# is off, and the sample is used).
FLAG_TORQUE_MISSING = 1
FLAG_SPEED_MISSING = 2
FLAG_TORQUE_REJECTED = 4
FLAG_SPEED_REJECTED = 8


@njit(cache=True)
def _update_masked(x, P, H, R, z, use0, use1):  # pragma: no cover - compiled
    """Joseph-form update with the components of z selected by use0/use1.

    Returns (x_post, P_post, nll term, nis, m)."""
    n = x.shape[0]
    m = int(use0) + int(use1)
    if m == 0:
        return x.copy(), P.copy(), 0.0, math.nan, 0
    Hm = np.empty((m, n))
    Rm = np.zeros((m, m))
    zm = np.empty(m)
    r = 0
    if use0:
        Hm[r] = H[0]
        Rm[r, r] = R[0, 0]
        zm[r] = z[0]
        r += 1
    if use1:
        Hm[r] = H[1]
        Rm[r, r] = R[1, 1]
        zm[r] = z[1]
        r += 1
    if use0 and use1:
        Rm[0, 1] = R[0, 1]
        Rm[1, 0] = R[1, 0]
    innov = zm - _mul(Hm, x.reshape((n, 1)), False)[:, 0]
    x_post, P_post, S, SI, _K = joseph_update(x, P, Hm, Rm, innov)
    nis = 0.0
    for i in range(m):
        for j in range(m):
            nis += innov[i] * SI[i, j] * innov[j]
    det = S[0, 0] if m == 1 else S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
    nll = 0.5 * (nis + math.log(det) + m * math.log(2.0 * math.pi))
    return x_post, P_post, nll, nis, m


@njit(cache=True)
def _gate(x, P, H, R, z, gate, run0, run1, max_reject):  # pragma: no cover - compiled
    """Which of the two components to use, and the new rejection run lengths.

    A component is rejected when its innovation exceeds ``gate`` standard deviations.  After
    ``max_reject`` rejections in a row the channel is re-acquired: its samples are used,
    whatever their innovation, until ``max_reject`` in a row fall inside the gate again (a
    lasting change is the model's or the plant's, not a spike).  ``run`` counts the
    rejections; ``max_reject + m`` means "re-acquiring, m inside in a row"."""
    use0 = z[0] == z[0]
    use1 = z[1] == z[1]
    rej0 = False
    rej1 = False
    if gate > 0.0:
        n = x.shape[0]
        for c in range(2):
            if (c == 0 and not use0) or (c == 1 and not use1):
                continue
            hx = 0.0
            for j in range(n):
                hx += H[c, j] * x[j]
            s = R[c, c]
            for i in range(n):
                for j in range(n):
                    s += H[c, i] * P[i, j] * H[c, j]
            outside = abs(z[c] - hx) > gate * math.sqrt(s)
            run = run0 if c == 0 else run1
            if run < max_reject:  # gating
                if outside:
                    run += 1
                    if c == 0:
                        use0 = False
                        rej0 = True
                    else:
                        use1 = False
                        rej1 = True
                else:
                    run = 0
            elif outside:  # re-acquiring: count the samples inside in a row
                run = max_reject
            else:
                run += 1
                if run >= 2 * max_reject:
                    run = 0
            if c == 0:
                run0 = run
            else:
                run1 = run
    return use0, use1, rej0, rej1, run0, run1


@njit(cache=True)
def _measure(
    k, x, P, z, H, R, gate, run0, run1, max_reject, xp, Pp, xf, Pf, flags, nis, nll
):  # pragma: no cover - compiled  # fmt: skip
    """The measurement half of a forward step, shared by every prediction model: stores the
    prior (x, P) of sample k, gates the measurement z, flags what is missing or rejected,
    updates with the rest and stores the posterior.  Returns (x, P, run0, run1)."""
    xp[k] = x
    Pp[k] = P
    use0, use1, rej0, rej1, run0, run1 = _gate(x, P, H, R, z, gate, run0, run1, max_reject)
    f = 0
    if z[0] != z[0]:
        f |= FLAG_TORQUE_MISSING
    if z[1] != z[1]:
        f |= FLAG_SPEED_MISSING
    if rej0:
        f |= FLAG_TORQUE_REJECTED
    if rej1:
        f |= FLAG_SPEED_REJECTED
    flags[k] = f
    x, P, dn, e, _ = _update_masked(x, P, H, R, z, use0, use1)
    nll[k] = dn
    nis[k] = e
    xf[k] = x
    Pf[k] = P
    return x, P, run0, run1


@njit(cache=True)
def linear_forward(
    y, table_index, Fs, Gs, Qs, torque, H, R, x_prev, P_prev, first_is_prior, gate, max_reject,
    xp, Pp, xf, Pf, Fk, flags, nis, nll,
):  # pragma: no cover - compiled  # fmt: skip
    """Kalman filter of a linear model over the rows of ``y`` (n_block, 2).

    Step k predicts with the table entry ``table_index[k]`` of (Fs, Gs, Qs) — one entry per
    distinct (interval, motor torque known) — and the held motor torque ``torque[k]``.
    ``x_prev``, ``P_prev``: the posterior of the sample before the block, or the prior of its
    first sample when ``first_is_prior``.  Fills xp, Pp, xf, Pf (priors, posteriors), Fk
    (the step matrices), flags, nis and nll (each sample's negative log-likelihood term);
    returns the posterior of the last sample.
    """
    nb = y.shape[0]
    x = x_prev.copy()
    P = P_prev.copy()
    run0 = 0
    run1 = 0
    for k in range(nb):
        if k > 0 or not first_is_prior:
            j = table_index[k]
            F = Fs[j]
            x = F @ x + Gs[j] * torque[k]
            P = _mul(_mul(F, P, False), F, True) + Qs[j]
            P = 0.5 * (P + P.T)
            Fk[k] = F
        else:
            Fk[k] = np.eye(x.shape[0])
        x, P, run0, run1 = _measure(
            k, x, P, y[k], H, R, gate, run0, run1, max_reject, xp, Pp, xf, Pf, flags, nis, nll
        )
    return x, P


@njit(cache=True)
def angle_forward(
    y, dts, torque, driven, m, J, kT, cv, Jd, cd, n, qc_free, qc_driven, H, R,
    x_prev, P_prev, first_is_prior, gate, max_reject, xp, Pp, xf, Pf, Fk, flags, nis, nll,
):  # pragma: no cover - compiled  # fmt: skip
    """Extended Kalman filter of the "angle" law over a block (see :func:`linear_forward`):
    each step propagates the state through the RK4 map of :func:`angle_step` and the
    covariance with its Jacobian, which is kept for the smoother."""
    nb = y.shape[0]
    x = x_prev.copy()
    P = P_prev.copy()
    run0 = 0
    run1 = 0
    for k in range(nb):
        if k > 0 or not first_is_prior:
            qc = qc_driven if driven[k] else qc_free
            x, F, Qd = angle_step(x, torque[k], driven[k], dts[k], m, J, kT, cv, Jd, cd, n, qc)
            P = _mul(_mul(F, P, False), F, True) + Qd
            P = 0.5 * (P + P.T)
            Fk[k] = F
        else:
            Fk[k] = np.eye(x.shape[0])
        x, P, run0, run1 = _measure(
            k, x, P, y[k], H, R, gate, run0, run1, max_reject, xp, Pp, xf, Pf, flags, nis, nll
        )
    return x, P


@njit(cache=True)
def rts_backward(xp, Pp, xf, Pf, Fk, x_last, P_last, xs, Ps):  # pragma: no cover - compiled
    """Rauch–Tung–Striebel pass: smoothed xs, Ps of a block from its forward quantities.

    ``x_last``, ``P_last``: the smoothed (or, at the end of the data, filtered) estimate of
    the block's last sample.  With C_k = P_f,k F_{k+1}ᵀ P_p,k+1⁻¹::

        x_s,k = x_f,k + C_k (x_s,k+1 − x_p,k+1),   P_s,k = P_f,k + C_k (P_s,k+1 − P_p,k+1) C_kᵀ
    """
    nb = xp.shape[0]
    xs[nb - 1] = x_last
    Ps[nb - 1] = P_last
    for k in range(nb - 2, -1, -1):
        # C = P_f F^T P_p^-1  <=>  P_p C^T = F P_f  (P_p symmetric)
        B = _mul(Fk[k + 1], Pf[k], False)
        Ct = np.linalg.solve(Pp[k + 1], B)
        C = Ct.T.copy()
        dx = xs[k + 1] - xp[k + 1]
        xs[k] = xf[k] + _mul(C, dx.reshape((dx.shape[0], 1)), False)[:, 0]
        Pn = Pf[k] + _mul(_mul(C, Ps[k + 1] - Pp[k + 1], False), C, True)
        Ps[k] = 0.5 * (Pn + Pn.T)


@njit(cache=True)
def _nll_update(x, P, H, R, z, n, PHt, K):  # pragma: no cover - compiled
    """In-place Kalman update with the finite components of z (≤ 2), Joseph-free form
    (P − K S Kᵀ, symmetrised; used only for likelihood evaluation).  Returns the nll term."""
    use0 = z[0] == z[0]
    use1 = z[1] == z[1]
    if not (use0 or use1):
        return 0.0
    # innovation covariance entries for the used rows
    for i in range(n):
        a = 0.0
        b = 0.0
        for j in range(n):
            a += P[i, j] * H[0, j]
            b += P[i, j] * H[1, j]
        PHt[i, 0] = a
        PHt[i, 1] = b
    s00 = R[0, 0]
    s11 = R[1, 1]
    s01 = R[0, 1]
    v0 = z[0]
    v1 = z[1]
    for j in range(n):
        s00 += H[0, j] * PHt[j, 0]
        s11 += H[1, j] * PHt[j, 1]
        s01 += H[0, j] * PHt[j, 1]
        if use0:
            v0 -= H[0, j] * x[j]
        if use1:
            v1 -= H[1, j] * x[j]
    if use0 and use1:
        det = s00 * s11 - s01 * s01
        i00, i11, i01 = s11 / det, s00 / det, -s01 / det
        nis = v0 * (i00 * v0 + i01 * v1) + v1 * (i01 * v0 + i11 * v1)
        for i in range(n):
            K[i, 0] = PHt[i, 0] * i00 + PHt[i, 1] * i01
            K[i, 1] = PHt[i, 0] * i01 + PHt[i, 1] * i11
        for i in range(n):
            x[i] += K[i, 0] * v0 + K[i, 1] * v1
        for i in range(n):
            for j in range(i, n):
                p = P[i, j] - (K[i, 0] * PHt[j, 0] + K[i, 1] * PHt[j, 1])
                P[i, j] = p
                P[j, i] = p
        return 0.5 * (nis + math.log(det) + 2.0 * math.log(2.0 * math.pi))
    c = 0 if use0 else 1
    s = s00 if use0 else s11
    v = v0 if use0 else v1
    for i in range(n):
        K[i, 0] = PHt[i, c] / s
    for i in range(n):
        x[i] += K[i, 0] * v
    for i in range(n):
        for j in range(i, n):
            p = P[i, j] - K[i, 0] * PHt[j, c]
            P[i, j] = p
            P[j, i] = p
    return 0.5 * (v * v / s + math.log(s) + math.log(2.0 * math.pi))


@njit(cache=True)
def _predict_cov(F, P, Q, n, T):  # pragma: no cover - compiled
    """P ← F P Fᵀ + Q in place (T is scratch n×n)."""
    for i in range(n):
        for j in range(n):
            a = 0.0
            for k in range(n):
                a += F[i, k] * P[k, j]
            T[i, j] = a
    for i in range(n):
        for j in range(i, n):
            a = Q[i, j]
            for k in range(n):
                a += T[i, k] * F[j, k]
            P[i, j] = a
            P[j, i] = a


@njit(cache=True)
def linear_nll(y, table_index, Fs, Gs, Qs, torque, H, R, x0, P0):  # pragma: no cover
    """Negative log-likelihood of a record under a linear model (no outlier gate, nothing
    stored): the objective of the calibration's likelihood fits."""
    n = x0.shape[0]
    x = x0.copy()
    P = P0.copy()
    xn = np.empty(n)
    T = np.empty((n, n))
    PHt = np.empty((n, 2))
    K = np.empty((n, 2))
    nll = 0.0
    for k in range(y.shape[0]):
        if k > 0:
            j = table_index[k]
            F = Fs[j]
            for i in range(n):
                a = Gs[j, i] * torque[k]
                for l in range(n):
                    a += F[i, l] * x[l]
                xn[i] = a
            x[:] = xn
            _predict_cov(F, P, Qs[j], n, T)
        nll += _nll_update(x, P, H, R, y[k], n, PHt, K)
        if not math.isfinite(nll):
            return math.inf
    return nll


@njit(cache=True)
def angle_nll(
    y, dts, torque, driven, m, J, kT, cv, Jd, cd, n_lobes, qc_free, qc_driven, H, R, x0, P0
):  # pragma: no cover
    """Negative log-likelihood of a record under the angle-law EKF (see :func:`linear_nll`)."""
    n = x0.shape[0]
    x = x0.copy()
    P = P0.copy()
    T = np.empty((n, n))
    PHt = np.empty((n, 2))
    K = np.empty((n, 2))
    nll = 0.0
    for k in range(y.shape[0]):
        if k > 0:
            qc = qc_driven if driven[k] else qc_free
            xn, F, Qd = angle_step(
                x, torque[k], driven[k], dts[k], m, J, kT, cv, Jd, cd, n_lobes, qc
            )
            x[:] = xn
            _predict_cov(F, P, Qd, n, T)
        nll += _nll_update(x, P, H, R, y[k], n, PHt, K)
        if not math.isfinite(nll):
            return math.inf
    return nll


@njit(cache=True)
def expm_small(A):  # pragma: no cover - compiled
    """Matrix exponential of a small matrix: scaling and squaring of a degree-18 Taylor
    polynomial (scaled to a norm ≤ 1/2, truncation below 1e-22 relative).  Plain loops, no
    BLAS: scipy's expm calls threaded BLAS, which on a loaded machine turns microseconds into
    milliseconds for an 8×8 matrix."""
    n = A.shape[0]
    norm = 0.0
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += abs(A[i, j])
        norm = max(norm, s)
    sq = 0
    while norm > 0.5:
        norm *= 0.5
        sq += 1
    scale = 0.5**sq
    X = A * scale
    E = np.eye(n)
    term = np.eye(n)
    for k in range(1, 19):
        term = _mul(term, X, False) / k
        E += term
    for _ in range(sq):
        E = _mul(E, E, False)
    return E


@njit(cache=True)
def van_loan(A, Qc, b, dt):  # pragma: no cover - compiled
    """Exact discretisation of ẋ = A x + b u + w (E[w wᵀ] = Qc δ): F = e^{A dt},
    G = ∫e^{As} b ds, Qd = ∫e^{As} Qc e^{Aᵀs} ds (Van Loan), as
    :meth:`TorsionalModel.linear_discretization` computes with scipy."""
    n = A.shape[0]
    F = expm_small(A * dt)
    # Qd is linear in Qc: scale Qc to the size of A dt, so the Van Loan matrix stays small
    # (a huge noise block would force many squarings and lose digits in F's blocks)
    a_norm = 0.0
    q_norm = 0.0
    for i in range(n):
        ra = 0.0
        rq = 0.0
        for j in range(n):
            ra += abs(A[i, j]) * dt
            rq += abs(Qc[i, j]) * dt
        a_norm = max(a_norm, ra)
        q_norm = max(q_norm, rq)
    scale = q_norm / max(a_norm, 1e-300) if q_norm > 0 else 1.0
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A * dt
    M[:n, n:] = Qc * (dt / scale)
    M[n:, n:] = A.T * dt
    E = expm_small(M)
    Qd = _mul(F, E[:n, n:].copy(), False) * scale
    Qd = 0.5 * (Qd + Qd.T)
    Mb = np.zeros((n + 1, n + 1))
    Mb[:n, :n] = A * dt
    Mb[:n, n] = b * dt
    G = expm_small(Mb)[:n, n].copy()
    return F, G, Qd
