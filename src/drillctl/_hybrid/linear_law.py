"""The sampled-data loop of a linear control law, inside the kernel.

:func:`run_linear_law` is the compiled fast path of a closed loop whose controller is
a :class:`~drillctl.controllers.base.LinearLaw`: at every sample it measures the surface
torque and drive speed (noise, bias, quantization, delay — the arithmetic of
:class:`~drillctl.measurement.MeasurementModel`), applies the law exactly as
``LinearLaw.apply`` does, and integrates the held-torque segment with the step loop
(:func:`~drillctl._hybrid.loop.integrate`, as :func:`~drillctl._hybrid.loop.advance` runs
it, with its scratch arrays allocated once for all the segments).  No Python runs per
sample, and no reference counts: a 100-s PI run of 10 000 samples took 12.4 ms through
``advance`` per sample, 8.7 ms so.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..codes import ST_RUNNING
from ..dynamics import P_KT, P_W0, P_WA, P_WR
from .handlers import grow_event_log
from .jit import INTERNAL, JIT, LEAF
from .layout import WI_FVALID, WI_NEV, WI_STATUS, WS_U
from .loop import integrate, new_scratch


@njit(**LEAF)
def reference_speed(t, p):  # pragma: no cover - compiled
    """ω_ref(t) = ω0 + ωa sin ωr t (rad/s)."""
    if p[P_WR] == 0.0:
        return p[P_W0]
    return p[P_W0] + p[P_WA] * math.sin(p[P_WR] * t)


@njit(**INTERNAL)
def measure(value, bias, noise, quant):  # pragma: no cover - compiled
    """One measured channel: true value + bias + noise, then quantized (step ``quant``)."""
    v = value + bias + noise
    if quant > 0.0:
        v = quant * math.floor(v / quant + 0.5)
    return v


@njit(nogil=True, **JIT)
def run_linear_law(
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
    La,
    Lb,
    Lc,
    Ld,
    Ll,
    z,
    u_max,
    du_max,
    u_offset,
    ts,
    noise,
    bias,
    quant,
    delay,
    meas_hist,
    u_log,
    pipe,
    bit,
    out_bit,
):  # pragma: no cover - compiled
    """Sampled-data loop of a LinearLaw inside the kernel (exactly ``LinearLaw.apply``).

    At each sample time ``t_samples[k]`` the surface torque and drive speed are measured
    (``noise[k]``, ``bias``, ``quant``, delayed by ``delay`` samples), the law gives
    the motor torque, which is held until ``t_samples[k + 1]``.  ``z`` is the law state
    (updated in place); the torque of each sample goes to ``u_log``.  ``pipe``, ``bit``,
    ``out_bit`` as for :func:`~drillctl._hybrid.loop.advance`; the surface torque is
    the top element's, k (φ_d − ψ_1) (ψ_1 = φ for the lumped string).
    """
    nz = z.shape[0]
    w = np.empty(5)
    zn = np.empty(nz)
    n = t_samples.shape[0]
    u_prev = ws[WS_U]
    K, Fd, y_new, y_old, ytmp, dy, before, gsub = new_scratch(y.shape[0])  # once for all
    kT = p[P_KT]
    i_top = 4 if pipe is None else 8  # the node below the top element: φ, or ψ_1
    for k in range(n - 1):
        tk = t_samples[k]
        meas_hist[k, 0] = measure(kT * (y[6] - y[i_top]), bias[0], noise[k, 0], quant[0])
        meas_hist[k, 1] = measure(y[7], bias[1], noise[k, 1], quant[1])
        kd = max(k - delay, 0)
        w[0] = reference_speed(tk, p)
        w[1] = meas_hist[kd, 0]
        w[2] = meas_hist[kd, 1]
        w[3] = y[5]
        w[4] = y[6] - y[4]
        vz = 0.0
        for i in range(nz):
            vz += Lc[i] * z[i]
        vw = 0.0
        for i in range(5):
            vw += Ld[i] * w[i]
        v = (vz + vw) + u_offset
        uu = min(max(v, -u_max), u_max)
        du = du_max * ts
        uu = min(max(uu, u_prev - du), u_prev + du)
        for i in range(nz):
            acc = 0.0
            for j in range(nz):
                acc += La[i, j] * z[j]
            for j in range(5):
                acc += Lb[i, j] * w[j]
            zn[i] = acc + Ll[i] * (uu - v)
        for i in range(nz):
            z[i] = zn[i]
        u_prev = uu
        u_log[k] = uu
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
