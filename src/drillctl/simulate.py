"""The simulator: :func:`simulate` and the segment stepper :class:`SegmentSimulator`.

>>> import drillctl
>>> from drillctl.scenario import Scenario
>>> res = drillctl.simulate(scenario=Scenario(table_speed=9.0, t_end=20.0, initial="steady"))
>>> res.status.success
True

Open loop (the paper): the table speed is prescribed, ``ω(t) = ω0 + ωa sin ωr t``.
Closed loop: pass a ``controller`` (and optionally ``drive``, ``measurement``,
``observer``); the drive inertia is then turned by the motor torque the controller
commands every ``controller.sample_time`` seconds, held in between (zero-order hold).
A controller with ``discrete_law()`` runs inside the compiled integrator (fast path),
and so does an MPC with the compiled QP (``compiled_law()`` not None); any other
controller, or any observer, runs in a Python loop over samples that calls the
compiled segment advance (slow path, :class:`SegmentSimulator`).

This module object is callable: ``drillctl.simulate(...)`` is :func:`simulate`.  What a
run *is* (:class:`~drillctl.scenario.Scenario`, :class:`~drillctl.scenario.SimulationOptions`,
the initial conditions) lives in :mod:`drillctl.scenario`, the progress bar and Ctrl-C in
:mod:`drillctl.progress`; their old names here still work, with a ``DeprecationWarning``.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import os
import sys
import threading
import time as _time
import types
import warnings
from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np

from .codes import DIVERGENCE_FACTOR, Status
from .dynamics import plant_model
from .errors import ConfigError, bad_value
from .measurement import MeasurementModel
from .parameters import DrillstringParameters, DriveParameters
from .progress import Progress
from .results import SimulationResult
from .scenario import Scenario, SimulationOptions, _real, initial_state

__all__ = [
    "SATURATION_FRACTION",
    "SATURATION_PERIODS",
    "SegmentSimulator",
    "judge_closed_loop",
    "simulate",
]


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else f"<{type(v).__name__} object>"


def _check_type(name: str, value: Any, cls: type, hint: str = "") -> None:
    if not isinstance(value, cls):
        raise ConfigError(f"{name} = {_short(value)}: expected a {cls.__name__}{hint}")


_BYTES_PER_OUTPUT_SAMPLE = 200
"""Memory of one output sample: the integrator's buffers (states, contact mode, torque,
time) and the result's copies of them (measured: 1.8 GB for 10^7 samples)."""


def _memory_bytes() -> float:
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):  # not POSIX: assume a 16 GiB machine
        return 16.0 * 2**30


def _output_times(t_end: float, dt: float) -> np.ndarray:
    ratio = t_end / dt * (1 + 1e-12)  # inf for t_end = 1e308: no int, but the same refusal
    n = math.floor(ratio) + 1 if math.isfinite(ratio) else math.inf
    need, have = n * _BYTES_PER_OUTPUT_SAMPLE, _memory_bytes()
    if need > have:
        raise ConfigError(
            f"t_end / output_dt = {t_end:g} s / {dt:g} s = {n:.3g} output samples need "
            f"≈ {need / 2**30:.3g} GiB, more than this machine's {have / 2**30:.3g} GiB; "
            "raise [simulation] output_dt or shorten t_end"
        )
    t = dt * np.arange(n)
    if t_end - t[-1] > 1e-9 * dt:
        t = np.append(t, t_end)
    else:
        t[-1] = t_end
    return t


def _provenance(
    params: DrillstringParameters,
    scenario: Scenario,
    options: SimulationOptions,
    extra: dict[str, Any],
) -> dict[str, Any]:
    from . import __version__

    return {
        "version": __version__,
        "parameters": params.to_dict(),
        "scenario": scenario.to_dict(),
        "options": options.to_dict(),
        **extra,
    }


class SegmentSimulator:
    """The plant integrated segment by segment with a held motor torque.

    Used by the Python closed loop (controllers without a compiled law, observers);
    usable directly::

        sim = SegmentSimulator(params, scenario, options, drive=DriveParameters())
        while sim.t < scenario.t_end:
            sim.advance(min(sim.t + 0.01, scenario.t_end), torque=u)
        result = sim.result()

    Parameters
    ----------
    params, scenario, options : as for :func:`simulate`.
    drive : DriveParameters or None
        None: the table speed is prescribed (``torque`` is then ignored).
    """

    def __init__(
        self,
        params: DrillstringParameters | None = None,
        scenario: Scenario | None = None,
        options: SimulationOptions | None = None,
        *,
        drive: DriveParameters | None = None,
        provenance: Mapping[str, Any] | None = None,
    ) -> None:
        from ._hybrid import Workspace

        self.params = DrillstringParameters() if params is None else params
        self.scenario = Scenario() if scenario is None else scenario
        self.options = SimulationOptions() if options is None else options
        self.model = plant_model(
            self.params,
            table_speed=self.scenario.table_speed,
            speed_amplitude=self.scenario.speed_amplitude,
            speed_frequency=self.scenario.speed_frequency,
            torsion=self.scenario.torsion,
            drive=drive,
        )
        o = self.options
        atol, rtol = o.tolerances(self.model)
        self.workspace = Workspace(
            initial_state(self.model, self.scenario.initial), self.model.packed,
            atol=atol, rtol=rtol, output_times=_output_times(self.scenario.t_end, o.output_dt),
            max_steps=o.max_steps, max_events=o.max_events,
            contact_entry_speed=o.contact_entry_speed, event_tol=o.event_tol,
            restart_offset=o.restart_offset, slip_tol=o.slip_tol, max_step=o.max_step,
            pipe=self.model.pipe_values, bit=self.model.bit_values, sampled=drive is not None,
        )  # fmt: skip
        """The kernel's arrays of this run (:class:`drillctl._hybrid.Workspace`)."""
        self.integration_seconds = 0.0
        self._provenance = dict(provenance or {})
        self.progress: Progress | None = None
        """A :class:`Progress` (set by :func:`simulate`): the compiled integration then
        runs in a worker thread, reports its time and stops cleanly on Ctrl-C."""

    @property
    def kernel_kind(self) -> dict[str, bool]:
        """What the compiled kernel is specialised for: ``pipe`` (a distributed pipe),
        ``friction`` (a friction bit law); the keywords of ``_hybrid.warm_up``."""
        return {"pipe": self.model.n_elements > 1, "friction": self.model.friction}

    @property
    def t(self) -> float:
        """Current time (s)."""
        return self.workspace.t

    @property
    def status(self) -> Status:
        status = self.workspace.status
        return Status.SUCCESS if status is None else status

    @property
    def running(self) -> bool:
        return self.workspace.running

    def set_torque(self, torque: float) -> None:
        """Hold the motor torque ``torque`` (N·m) from now on."""
        try:
            u = float(torque)
        except (TypeError, ValueError):
            u = math.nan
        # refused here with its name; the kernel itself would only end with NONFINITE
        if not math.isfinite(u):
            raise bad_value("torque", torque, "a finite motor torque in N·m")
        self.workspace.set_torque(u)

    def advance(self, t_stop: float, torque: float | None = None) -> np.ndarray:
        """Integrate to ``t_stop`` (s) with the torque held; returns the state there
        (``model.n_states``,)."""
        _real("t_stop", t_stop)  # inf would run on to max_steps, NaN would return at once
        if torque is not None:
            self.set_torque(torque)
        work = self.workspace
        if not work.running:
            return work.state.copy()
        _warm_up("advance", self)  # loaded on first use (a compiled closed loop never needs it)
        t0 = _time.perf_counter()
        _run_kernel(self, functools.partial(work.advance, t_stop))
        self.integration_seconds += _time.perf_counter() - t0
        return work.state.copy()

    def result(
        self,
        controller_log: dict[str, np.ndarray] | None = None,
        controller_stats: Mapping[str, Any] | None = None,
    ) -> SimulationResult:
        """The :class:`SimulationResult` of what has been integrated so far."""
        work = self.workspace
        out = work.samples()
        code = work.status_code
        status = (
            Status.SUCCESS
            if code == 0 and self.t >= self.scenario.t_end
            else Status.from_code(max(code, 1))
        )
        model = self.model
        lumped_paper = model.n_elements == 1 and not model.friction
        return SimulationResult(
            time=out.time,
            states=out.states,
            contact_state=out.contact_state,
            motor_torque=out.motor_torque if model.has_drive else None,
            events=work.event_log(),
            status=status,
            counters=work.counters,
            integration_seconds=self.integration_seconds,
            lumped=model.lumped,
            table_speed=self.scenario.table_speed,
            provenance=_provenance(self.params, self.scenario, self.options, self._provenance),
            controller_log=dict(controller_log or {}),
            controller_stats=dict(controller_stats or {}),
            state_labels=model.state_labels(),
            state_units=model.state_units(),
            bit_state=out.bit_state,
            string=None if lumped_paper else model.string,
        )


def _warm_up(which: str, sim: SegmentSimulator) -> None:
    """Load (or compile) one kernel before anything is timed: ``integration_seconds``
    is the compiled integration alone."""
    from ._hybrid import warm_up

    warm_up(which, **sim.kernel_kind)


def _run_kernel(sim: SegmentSimulator, call: Callable[[], None]) -> None:
    """``call()`` (a compiled integration of ``sim.workspace``), in a worker thread when
    ``sim`` shows progress: the main thread reports the kernel's time and turns Ctrl-C
    into its abort flag, so that the run stops at its next step with nothing lost."""
    progress = sim.progress
    if progress is None:
        call()
        return
    work = sim.workspace
    out: dict[str, Any] = {}
    done = threading.Event()  # not Thread.join: a join cut short by Ctrl-C can return early

    def target() -> None:
        try:
            call()
        except BaseException as exc:  # pragma: no cover - re-raised below
            out["error"] = exc
        finally:
            done.set()

    threading.Thread(target=target, name="drillctl-integration", daemon=True).start()
    try:
        while not done.wait(0.1):
            progress.update(work.t)
        progress.update(work.t)
    except KeyboardInterrupt:
        work.request_abort()  # the kernel stops before its next step
        done.wait()
    if "error" in out:
        raise out["error"]


def _sample_times(t_end: float, ts: float) -> np.ndarray:
    n = math.ceil(t_end / ts * (1 - 1e-12))
    t = ts * np.arange(n + 1)
    t[-1] = min(t[-1], t_end)
    if t[-1] < t_end:
        t = np.append(t, t_end)
    return t


def simulate(
    params: DrillstringParameters | None = None,
    scenario: Scenario | None = None,
    options: SimulationOptions | None = None,
    *,
    drive: DriveParameters | None = None,
    controller: Any = None,
    observer: Any = None,
    measurement: MeasurementModel | None = None,
    state_source: Literal["true", "observer"] = "true",
    progress: bool | Callable[[float, float], object] = False,
) -> SimulationResult:
    """Simulate the drillstring with impacts and wall contact.

    Parameters
    ----------
    params : DrillstringParameters, optional
        Plant inputs (Table 1 defaults).
    scenario : Scenario, optional
        Table speed, horizon, initial condition, torsion on/off (defaults: ω0 = 9 rad/s
        from rest for 100 s).
    options : SimulationOptions, optional
        Tolerances, output rate, guards.
    drive : DriveParameters, optional
        Top drive turned by the controller (default drive when a controller is given).
    controller : Controller, optional
        ``step(t, y, r) -> u`` with ``y`` in the order of
        :data:`drillctl.controllers.base.MEASUREMENT_LABELS` and ``r = ω0 + ωa sin ωr t``.
        None: open loop, the table speed is prescribed.
    observer : Observer, optional
        Fed the measured surface torque and drive speed and the applied torque every
        sample; its ``bit_speed`` and ``twist`` replace the true values in ``y`` when
        ``state_source = "observer"``.
    measurement : MeasurementModel, optional
        Sensor model of the two surface channels (default: ideal sensors).
    state_source : "true" or "observer"
        Where ``y[2:4]`` (bit speed, twist) come from.
    progress : bool or callable, optional
        True: a progress bar of the simulated time on stderr (tqdm, on a terminal); a
        callable is called as ``progress(t, t_end)`` about ten times a second.  Either
        way Ctrl-C then stops the run at its next step and returns what was integrated,
        with status ``INTERRUPTED``, instead of raising ``KeyboardInterrupt`` (without
        ``progress`` the compiled integration cannot be interrupted).  The run is the
        same bit for bit with or without it.

    Returns
    -------
    SimulationResult
        A run that ends early has a non-success ``status``; nothing is raised for it.
    """
    params = DrillstringParameters() if params is None else params
    scenario = Scenario() if scenario is None else scenario
    options = SimulationOptions() if options is None else options
    _check_type(
        "params",
        params,
        DrillstringParameters,
        "; pass the scenario as scenario=..." if isinstance(params, Scenario) else "",
    )
    _check_type("scenario", scenario, Scenario)
    _check_type("options", options, SimulationOptions)
    for name, value, cls in (("drive", drive, DriveParameters),
                             ("measurement", measurement, MeasurementModel)):  # fmt: skip
        if value is not None:
            _check_type(name, value, cls)
    if controller is not None and not (
        callable(getattr(controller, "step", None)) and hasattr(controller, "sample_time")
    ):
        raise ConfigError(
            f"controller = {_short(controller)}: expected a controller object with step(t, y, r) "
            "and sample_time, e.g. drillctl.controllers.make_controller(name, params, drive)"
        )
    if observer is not None and not all(
        callable(getattr(observer, m, None)) for m in ("reset", "step")
    ):
        raise ConfigError(
            f"observer = {_short(observer)}: expected an observer object with reset() and "
            "step(t, y, u), e.g. drillctl.observers.make_observer(name, params, drive)"
        )
    if state_source not in ("true", "observer"):
        raise bad_value("state_source", state_source, "'true' or 'observer'")
    if state_source == "observer" and observer is None:
        raise bad_value("state_source", state_source, "an observer when state_source = 'observer'")
    if not (isinstance(progress, bool) or callable(progress)):
        raise bad_value("progress", progress, "True, False or a callable progress(t, t_end)")
    report = None if progress is True or progress is False else progress
    meter = Progress(scenario.t_end, report) if progress is not False else None
    if controller is None:
        if drive is not None or observer is not None or measurement is not None:
            raise ConfigError(
                "drive, observer and measurement need a controller: "
                "without one the table speed is prescribed"
            )
        sim = SegmentSimulator(params, scenario, options)
        sim.progress = meter
        try:
            sim.advance(scenario.t_end)
        finally:
            if meter is not None:
                meter.close()
        return sim.result()
    drive = DriveParameters() if drive is None else drive
    measurement = MeasurementModel() if measurement is None else measurement
    ts = float(controller.sample_time)
    if not ts > 0:
        raise bad_value("controller.sample_time", ts, "> 0 s")
    extra = {"controller": type(controller).__name__, "measurement": measurement.to_dict()}
    sim = SegmentSimulator(params, scenario, options, drive=drive, provenance=extra)
    t_samples = _sample_times(scenario.t_end, ts)
    n_s = t_samples.shape[0]
    noise = measurement.noise(n_s)
    u_log = np.full(n_s, np.nan)
    meas_hist = np.zeros((n_s, 2))
    law = getattr(controller, "discrete_law", None)
    compiled_law = getattr(controller, "compiled_law", None)
    in_kernel = observer is None and state_source == "true"
    try:
        if law is not None and in_kernel:
            sim.progress = meter
            result = _run_compiled_law(
                sim, controller.discrete_law(), t_samples, noise, measurement, meas_hist, u_log
            )
        elif callable(compiled_law) and in_kernel and compiled_law() is not None:
            sim.progress = meter
            result = _run_compiled_mpc(
                sim, controller, t_samples, noise, measurement, meas_hist, u_log
            )
        else:
            result = _run_python_loop(
                sim, controller, observer, state_source, t_samples, noise, measurement,
                meas_hist, u_log, meter,
            )  # fmt: skip
    finally:
        if meter is not None:
            meter.close()
    stats = getattr(controller, "stats", None)
    if stats is not None and callable(getattr(stats, "summary", None)):
        result.controller_stats.update(stats.summary())
    return judge_closed_loop(result, scenario, drive)


SATURATION_FRACTION = 0.5
"""A closed loop is saturation-dominated (a warning) when its motor torque sits at
±max_torque (or moves at its rate limit) for more than this fraction of the judged window:
the last :data:`~drillctl.metrics.SSI_WINDOW` of the run, where its metrics are taken."""

SATURATION_PERIODS = 2.0
"""The judged window must span this many torsional periods 2π/ω_s: over a shorter one the
start-up (the drive accelerating from rest at its limits) is all there is to see."""


def judge_closed_loop(
    result: SimulationResult, scenario: Scenario, drive: DriveParameters
) -> SimulationResult:
    """``result`` with what a closed loop's status does not say by itself.

    * Diverged: the drive or the bit turned faster than
      :data:`~drillctl.codes.DIVERGENCE_FACTOR` × the largest reference ω0 + ωa (at
      least 1 rad/s) — status :attr:`~drillctl.codes.Status.DIVERGED` (unless the run
      already ended otherwise) and a warning naming the speed, its peak and when it
      passed the bound.
    * Saturation-dominated: the held motor torque at ±``drive.max_torque`` for more
      than :data:`SATURATION_FRACTION` of the last half of the run (its metric window,
      when that spans :data:`SATURATION_PERIODS` torsional periods) — a warning with the
      time at the limit and how often it switched between the two limits; or moved at its
      rate limit ``drive.max_torque_rate`` in more than that fraction of its steps.
    """
    warnings = list(result.warnings)
    status = result.status
    bound = DIVERGENCE_FACTOR * max(scenario.table_speed + scenario.speed_amplitude, 1.0)
    for name, speed in (("drive speed", result.drive_speed), ("bit speed", result.bit_speed)):
        beyond = np.flatnonzero(~(np.abs(speed) <= bound))  # NaN counts as beyond
        if beyond.size:
            k = int(beyond[0])
            peak = float(np.nanmax(np.abs(speed))) if np.isfinite(speed).any() else math.nan
            warnings.append(
                f"the {name} passed {bound:g} rad/s ({DIVERGENCE_FACTOR:g} x the largest "
                f"reference) at t = {result.time[k]:.4g} s and reached {peak:.3g} rad/s: the "
                "closed loop diverged"
            )
            if status is Status.SUCCESS:
                status = Status.DIVERGED
            break
    warnings += _saturation_warnings(result, drive)
    if status is result.status and len(warnings) == len(result.warnings):
        return result
    return dataclasses.replace(result, status=status, warnings=tuple(warnings))


def _saturation_warnings(result: SimulationResult, drive: DriveParameters) -> list[str]:
    """The warnings of a loop dominated by its torque or rate limit (see
    :func:`judge_closed_loop`), judged over the window of its metrics."""
    from .metrics import SSI_WINDOW

    log = result.controller_log
    if "time" not in log or "motor_torque" not in log or result.n_time < 2:
        return []
    t_start, t_end = float(result.time[0]), float(result.time[-1])
    t0 = t_end - SSI_WINDOW * (t_end - t_start)
    if t_end - t0 < SATURATION_PERIODS * 2.0 * math.pi / result.lumped.omega_s:
        return []
    t = np.asarray(log["time"], dtype=float)
    u = np.asarray(log["motor_torque"], dtype=float)
    t_run = np.append(t[t < t_end], t_end)
    held = u[: t_run.size - 1]  # held[k] on [t_run[k], t_run[k+1])
    dt = np.clip(np.minimum(t_run[1:], t_end) - np.maximum(t_run[:-1], t0), 0.0, None)
    span = float(np.sum(dt))
    out = []
    at_limit = np.isfinite(held) & (np.abs(held) >= drive.max_torque * (1.0 - 1e-9))
    t_sat = float(np.sum(dt[at_limit]))
    if span > 0 and t_sat > SATURATION_FRACTION * span:
        side = np.sign(held[at_limit & (dt > 0)])
        switches = int(np.count_nonzero(np.diff(side) != 0))
        out.append(
            f"the motor torque sat at its limit ±{drive.max_torque:g} N·m for "
            f"{100 * t_sat / span:.0f} % of the last {span:.4g} s ({t_sat:.4g} s), switching "
            f"between +limit and -limit {switches} times: the loop is saturation-dominated "
            "(its response is the limits', not the controller's); lower the gains or raise "
            "[drive] max_torque"
        )
    # the rate limit: steps inside the window that moved the torque by the most it may
    du, ts = np.abs(np.diff(held)), np.diff(t_run)[:-1]
    inside = t_run[1:-1] >= t0
    at_rate = inside & np.isfinite(du) & (du >= drive.max_torque_rate * ts * (1.0 - 1e-6))
    n = int(np.count_nonzero(inside))
    if n and np.count_nonzero(at_rate) > SATURATION_FRACTION * n:
        out.append(
            f"the motor torque moved at its rate limit {drive.max_torque_rate:g} N·m/s in "
            f"{100 * np.count_nonzero(at_rate) / n:.0f} % of the controller steps of the last "
            f"{span:.4g} s: the loop is rate-limit-dominated (its response is the limit's, "
            "not the controller's); lower the gains or raise [drive] max_torque_rate"
        )
    return out


def _run_compiled_law(
    sim: SegmentSimulator,
    law: Any,
    t_samples: np.ndarray,
    noise: np.ndarray,
    measurement: MeasurementModel,
    meas_hist: np.ndarray,
    u_log: np.ndarray,
) -> SimulationResult:
    _warm_up("linear_law", sim)
    sim.set_torque(float(law.u_initial))
    z = np.array(law.z_initial, dtype=float)
    t0 = _time.perf_counter()
    _run_kernel(sim, lambda: sim.workspace.run_linear_law(
        t_samples, A=law.A, B=law.B, C=law.C, D=law.D, L=law.L, z=z, u_max=law.u_max,
        du_max=law.du_max, u_offset=law.u_offset, sample_time=law.sample_time, noise=noise,
        bias=measurement.bias, quantization=measurement.quantization,
        delay=measurement.delay_samples, measured=meas_hist, torque_log=u_log,
    ))  # fmt: skip
    sim.integration_seconds += _time.perf_counter() - t0
    return sim.result(
        {"time": t_samples, "motor_torque": u_log, "measured": meas_hist.T.copy(), "law_state": z}
    )


def _run_compiled_mpc(
    sim: SegmentSimulator,
    controller: Any,
    t_samples: np.ndarray,
    noise: np.ndarray,
    measurement: MeasurementModel,
    meas_hist: np.ndarray,
    u_log: np.ndarray,
) -> SimulationResult:
    """The closed loop of an MPC with the compiled QP (``MPCOptions(solver="compiled")``)
    inside the kernel: the same commands as :func:`_run_python_loop` stepping it, bit
    for bit (``tests/controllers/test_mpc_compiled.py``)."""
    _warm_up("mpc_law", sim)
    controller.reset()
    law, state = controller.compiled_law()
    n = t_samples.shape[0]
    status = np.full(n, -1, dtype=np.int64)
    iterations = np.zeros(n, dtype=np.int64)
    t0 = _time.perf_counter()
    _run_kernel(sim, lambda: sim.workspace.run_mpc_law(
        t_samples, law=law, state=state, noise=noise, bias=measurement.bias,
        quantization=measurement.quantization, delay=measurement.delay_samples,
        measured=meas_hist, torque_log=u_log, status_log=status, iteration_log=iterations,
    ))  # fmt: skip
    sim.integration_seconds += _time.perf_counter() - t0
    ran = status >= 0
    controller.record_compiled_run(status[ran], iterations[ran])
    return sim.result({"time": t_samples, "motor_torque": u_log, "measured": meas_hist.T.copy()})


def _run_python_loop(
    sim: SegmentSimulator,
    controller: Any,
    observer: Any,
    state_source: str,
    t_samples: np.ndarray,
    noise: np.ndarray,
    measurement: MeasurementModel,
    meas_hist: np.ndarray,
    u_log: np.ndarray,
    meter: Progress | None = None,
) -> SimulationResult:
    # Per sample only what changes is computed: times and references are Python lists
    # made once (the same numbers as indexing the arrays), the plant state is read as
    # Python floats, and the observer is only touched when there is one.
    p = sim.model
    k_T = p.surface_stiffness  # of the top element: k_T for the lumped string
    i_top = 4 if p.n_elements == 1 else 8  # the node below it: φ, or ψ_1
    delay = measurement.delay_samples
    n = t_samples.shape[0]
    est = np.full((n, 2), np.nan)
    times = t_samples.tolist()
    if p.speed_frequency:
        w0, wa, wr = p.table_speed, p.speed_amplitude, p.speed_frequency
        refs = [w0 + wa * math.sin(wr * tk) for tk in times]
    else:
        refs = [p.table_speed + 0.0] * n
    from_observer = state_source == "observer"
    step = controller.step
    u_prev = math.nan
    controller.reset()
    if observer is not None:
        observer.reset()
    y = np.empty(4)
    plant_state = sim.workspace.state  # the kernel's array, updated by every advance
    next_report = 0.0
    try:
        for k in range(n - 1):
            tk = times[k]
            state = plant_state.tolist()
            phi, phi_dot, phi_d, omega_d = state[4], state[5], state[6], state[7]
            meas_hist[k] = measurement.apply(
                np.array([k_T * (phi_d - state[i_top]), omega_d]), noise[k]
            )
            m = meas_hist[k - delay if k >= delay else 0]
            y[0], y[1] = m[0], m[1]
            if observer is not None:
                observer.step(tk, m.copy(), u_prev)
                est[k] = (observer.bit_speed, observer.twist)
            if from_observer:
                y[2], y[3] = est[k]
            else:
                y[2], y[3] = phi_dot, phi_d - phi
            u = float(step(tk, y.copy(), refs[k]))
            if not math.isfinite(u):
                raise ConfigError(
                    f"controller {type(controller).__name__} returned u = {u!r} at t = {tk:g} s; "
                    "expected a finite torque"
                )
            u_log[k] = u
            u_prev = u
            sim.advance(times[k + 1], torque=u)
            if not sim.running:
                break
            if meter is not None and k % 50 == 0 and _time.monotonic() >= next_report:
                meter.update(times[k + 1])
                next_report = _time.monotonic() + 0.1
    except KeyboardInterrupt:
        if meter is None:
            raise
        sim.workspace.mark_interrupted()  # keep what was integrated
    log = {"time": t_samples, "motor_torque": u_log, "measured": meas_hist.T.copy()}
    if observer is not None:
        log["estimate"] = est.T.copy()
    return sim.result(log)


# --------------------------------------------------------------- the callable module
_MOVED = {
    "INITIAL_CONDITIONS": "drillctl.scenario",
    "Scenario": "drillctl.scenario",
    "SimulationOptions": "drillctl.scenario",
    "initial_state": "drillctl.scenario",
    "Progress": "drillctl.progress",
}
"""Names this module used to define, and where they live now."""


class _SimulateModule(types.ModuleType):
    """``drillctl.simulate``: this module, and, called, :func:`simulate`.

    The submodule owns the name ``drillctl.simulate`` (importing it binds the module to
    the package attribute), so the module itself is made callable, which lets
    ``drillctl.simulate(...)`` and ``from drillctl.simulate import simulate`` both work.
    Reading a name that moved warns; the module's own code reads its globals directly
    and does not.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> SimulationResult:
        return simulate(*args, **kwargs)

    def __getattribute__(self, name: str) -> Any:
        if name in _MOVED:
            home = _MOVED[name]
            warnings.warn(
                f"drillctl.simulate.{name} is deprecated: it lives in {home} "
                f"(from {home} import {name})",
                DeprecationWarning,
                stacklevel=2,
            )
            return getattr(importlib.import_module(home), name)
        return super().__getattribute__(name)


sys.modules[__name__].__class__ = _SimulateModule
