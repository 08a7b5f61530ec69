"""Summary metrics of a simulated run.

All time averages are trapezoid-weighted over the output samples (the samples are
equally spaced except possibly the last, so weighting matters only there, but
the definition is right for any sampling).

Thresholds are named constants:

* :data:`STICK_SPEED_FRACTION` — the bit "sticks" while φ̇ < 10 % of the table speed ω0;
* :data:`WHIRL_RADIUS_FRACTION` — whirl direction is counted only where r > 5 % of b_c,
  since the whirl rate of a collar near the centre is noise;
* :data:`SSI_WINDOW` — SSI and bit-speed statistics use the last half of the run by
  default (after the start-up transient).

SSI = (max φ̇ - min φ̇) / (2 mean φ̇) over the window (the usual stick–slip severity of
drillstring simulators; 0 for steady rotation, about 1 for full stick–slip).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import DataError, bad_value

if TYPE_CHECKING:  # pragma: no cover
    from .results import SimulationResult

__all__ = [
    "SSI_WINDOW",
    "STICK_SPEED_FRACTION",
    "WHIRL_RADIUS_FRACTION",
    "compute_metrics",
    "controller_effort",
    "ssi",
    "stick_fraction",
    "time_mean",
    "whirl_fractions",
    "window_metrics",
]

STICK_SPEED_FRACTION = 0.10
WHIRL_RADIUS_FRACTION = 0.05
SSI_WINDOW = 0.5


def _weights(t: np.ndarray) -> np.ndarray:
    """Trapezoid weights of the samples ``t`` (s), summing to t[-1] - t[0]."""
    if t.size < 2:
        return np.ones_like(t)
    dt = np.diff(t)
    w = np.zeros_like(t)
    w[:-1] += 0.5 * dt
    w[1:] += 0.5 * dt
    return w


def time_mean(t: np.ndarray, v: np.ndarray) -> float:
    """Trapezoid time average of ``v`` over ``t``."""
    w = _weights(t)
    return float(np.sum(w * v) / np.sum(w))


def _window(t: np.ndarray, window: float) -> np.ndarray:
    """Boolean mask of the last ``window`` fraction of the run."""
    if not 0.0 < window <= 1.0:  # also refuses NaN
        raise bad_value("window", window, "a fraction of the run in (0, 1]")
    t0 = t[-1] - window * (t[-1] - t[0])
    return t >= t0


def _series(t: np.ndarray, v: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    t, v = np.asarray(t, dtype=float), np.asarray(v, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise DataError(f"time: expected a series of shape (n_time,) with n_time >= 1, "
                        f"found shape {t.shape}")  # fmt: skip
    if v.shape != t.shape:
        raise DataError(f"{name}: expected the shape of time {t.shape}, found {v.shape}")
    return t, v


def ssi(t: np.ndarray, bit_speed: np.ndarray, window: float = SSI_WINDOW) -> float:
    """Stick–slip severity (max - min) / (2 mean) of the bit speed over the last ``window``."""
    t, bit_speed = _series(t, bit_speed, "bit_speed")
    m = _window(t, window)
    mean = time_mean(t[m], bit_speed[m])
    # SSI is defined for forward drilling only: NaN when the bit does not turn forward on average
    return (
        float((bit_speed[m].max() - bit_speed[m].min()) / (2.0 * mean))
        if mean > 0
        else float("nan")
    )


def stick_fraction(
    t: np.ndarray, bit_speed: np.ndarray, table_speed: float, window: float = 1.0
) -> float:
    """Time fraction with φ̇ < STICK_SPEED_FRACTION · ω0 over the last ``window``."""
    t, bit_speed = _series(t, bit_speed, "bit_speed")
    m = _window(t, window)
    return time_mean(t[m], (bit_speed[m] < STICK_SPEED_FRACTION * table_speed).astype(float))


def whirl_fractions(result: SimulationResult, window: float = 1.0) -> tuple[float, float]:
    """Time fractions of forward (θ̇ φ̇ > 0) and backward (θ̇ φ̇ < 0) whirl.

    Counted only where r > WHIRL_RADIUS_FRACTION · b_c; fractions are of the whole window.
    """
    t = result.time
    m = _window(t, window)
    far = result.r_over_bc > WHIRL_RADIUS_FRACTION
    sign = np.sign(np.nan_to_num(result.whirl_rate) * result.bit_speed)
    fwd = (far & (sign > 0)).astype(float)
    bwd = (far & (sign < 0)).astype(float)
    return time_mean(t[m], fwd[m]), time_mean(t[m], bwd[m])


def _held_rms_peak(
    t: np.ndarray, u: np.ndarray, t0: float, t1: float = np.inf
) -> tuple[float, float]:
    """RMS and peak |u| over [t0, t1] of a held signal: ``u[k]`` holds on [t[k], t[k+1])."""
    lo = np.maximum(t[:-1], t0)
    dt = np.clip(np.minimum(t[1:], t1) - lo, 0.0, None)
    uk = u[:-1]
    keep = (dt > 0) & np.isfinite(uk)
    if not np.any(keep):
        return float("nan"), float("nan")
    rms = float(np.sqrt(np.sum(dt[keep] * uk[keep] ** 2) / np.sum(dt[keep])))
    return rms, float(np.max(np.abs(uk[keep])))


def _held_torque(result: SimulationResult) -> tuple[np.ndarray, np.ndarray] | None:
    """The motor torque as held samples ``(t, u)`` over what was integrated, or None (open loop)."""
    log = result.controller_log
    if "time" in log and "motor_torque" in log:
        t, u = np.asarray(log["time"], float), np.asarray(log["motor_torque"], float)
    elif result.motor_torque is not None:
        t, u = result.time, result.motor_torque
    else:
        return None
    if t.size < 2:
        return None
    t_end = float(result.time[-1])
    # only what was integrated (a run that ends early has NaN torque after its end)
    n = int(np.searchsorted(t, t_end, side="right"))
    t_run = np.append(t[:n], t_end) if n and t[n - 1] < t_end else t[:n]
    u_run = np.append(u[:n], np.nan) if t_run.size > n else u[:n]
    return t_run, u_run


def controller_effort(result: SimulationResult, window: float = SSI_WINDOW) -> dict[str, float]:
    """RMS and peak motor torque (N·m) over the run and over the last ``window`` of it.

    The torque is the controller's held output: ``result.controller_log["motor_torque"]``
    at the controller samples ``controller_log["time"]`` (each value held until the next
    sample, so the RMS is exact for the zero-order hold); without a log, the torque at
    the output samples.  Empty for an open-loop run (no motor torque).
    """
    held = _held_torque(result)
    if held is None:
        return {}
    t_run, u_run = held
    t_end = float(result.time[-1])
    t_start = float(result.time[0])
    t_win = t_end - window * (t_end - t_start)
    rms, peak = _held_rms_peak(t_run, u_run, t_start)
    rms_w, peak_w = _held_rms_peak(t_run, u_run, t_win)
    return {
        "motor_torque_rms": rms,
        "motor_torque_peak": peak,
        "motor_torque_rms_window": rms_w,
        "motor_torque_peak_window": peak_w,
    }


def compute_metrics(result: SimulationResult, window: float = SSI_WINDOW) -> dict[str, Any]:
    """The metrics of a run as a JSON-ready dict (SI units).

    Keys: ``impacts``, ``impacts_by_mode``, ``contact_time`` (s, time-weighted over
    the samples in sustained contact), ``r_max`` (max r / b_c), ``bit_speed_min``,
    ``bit_speed_max``, ``bit_speed_mean`` (time-weighted over the whole run),
    ``bit_speed_mean_window``, ``ssi``, ``stick_fraction`` (over the whole run),
    ``forward_whirl_fraction``, ``backward_whirl_fraction``, ``surface_torque_mean``,
    ``tob_mean``, ``events``; with a controller also those of :func:`controller_effort`.
    """
    t, w = result.time, result.bit_speed
    in_contact = (result.contact_state != 0).astype(float)
    fwd, bwd = whirl_fractions(result)
    m = _window(t, window)
    return {
        "impacts": int(result.impacts.shape[0]),
        "impacts_by_mode": result.impacts_by_mode(),
        "contact_time": float(np.sum(_weights(t) * in_contact)) if t.size > 1 else 0.0,
        "r_max": float(result.r_over_bc.max()),
        "bit_speed_min": float(w.min()),
        "bit_speed_max": float(w.max()),
        "bit_speed_mean": time_mean(t, w),
        "bit_speed_mean_window": time_mean(t[m], w[m]),
        "ssi": ssi(t, w, window),
        "stick_fraction": stick_fraction(t, w, result.table_speed),
        "forward_whirl_fraction": fwd,
        "backward_whirl_fraction": bwd,
        "surface_torque_mean": time_mean(t, result.surface_torque),
        "tob_mean": time_mean(t, result.tob),
        "events": int(result.events.shape[0]),
        **controller_effort(result, window),
    }


def window_metrics(
    result: SimulationResult, t0: float, t1: float, table_speed: float | None = None
) -> dict[str, float]:
    """Metrics over the absolute time window ``[t0, t1]`` (s), as sweeps tabulate them.

    Trapezoid-weighted over the output samples in the window, with the thresholds of
    this module.  ``table_speed`` (rad/s, ω0 of the stick threshold) defaults to the
    run's.  Keys (units): ``ssi`` (1; NaN if the mean bit speed is not positive),
    ``stick_fraction`` (1), ``r_max`` (max r/b_c), ``impacts`` (count) and
    ``impact_rate`` (1/s) in the window, ``contact_time`` (s) and ``contact_fraction``
    (1) of sustained wall contact, ``forward_whirl_fraction`` and
    ``backward_whirl_fraction`` (1), ``surface_torque_fluctuation`` (N·m, weighted
    standard deviation), ``bit_speed_mean/min/max`` (rad/s), ``effort_rms`` and
    ``effort_peak`` (N·m, held motor torque; NaN in open loop).

    Raises
    ------
    ConfigError
        If the window holds fewer than two output samples.
    """
    t = result.time
    m = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if np.count_nonzero(m) < 2:
        raise bad_value(
            "t0, t1",
            (t0, t1),
            f"a window t0 < t1 inside the run [{t[0]:g}, {t[-1]:g}] s",
            "it holds fewer than two output samples",
        )
    tw = t[m]
    w = _weights(tw)
    span = float(np.sum(w))

    def mean(v: np.ndarray) -> float:
        return float(np.sum(w * v) / span)

    w0 = result.table_speed if table_speed is None else table_speed
    bit = result.bit_speed[m]
    bit_mean = mean(bit)
    r = result.r_over_bc[m]
    sign = np.sign(np.nan_to_num(result.whirl_rate[m]) * bit)
    far = r > WHIRL_RADIUS_FRACTION
    torque = result.surface_torque[m]
    impacts = result.impacts["time"]
    n_imp = int(np.count_nonzero((impacts >= t0) & (impacts <= t1)))
    contact = mean((result.contact_state[m] != 0).astype(float)) * span
    effort_rms = effort_peak = float("nan")
    held = _held_torque(result)
    if held is not None:
        effort_rms, effort_peak = _held_rms_peak(*held, t0, t1)
    return {
        "ssi": float((bit.max() - bit.min()) / (2.0 * bit_mean)) if bit_mean > 0 else float("nan"),
        "stick_fraction": mean((bit < STICK_SPEED_FRACTION * w0).astype(float)),
        "r_max": float(r.max()),
        "impacts": float(n_imp),
        "impact_rate": n_imp / span,
        "contact_time": contact,
        "contact_fraction": contact / span,
        "forward_whirl_fraction": mean((far & (sign > 0)).astype(float)),
        "backward_whirl_fraction": mean((far & (sign < 0)).astype(float)),
        "surface_torque_fluctuation": float(np.sqrt(max(mean((torque - mean(torque)) ** 2), 0.0))),
        "bit_speed_mean": bit_mean,
        "bit_speed_min": float(bit.min()),
        "bit_speed_max": float(bit.max()),
        "effort_rms": effort_rms,
        "effort_peak": effort_peak,
    }
