"""The Python side of the kernel: :class:`Workspace` owns the arrays of one integration.

A :class:`Workspace` allocates everything the compiled kernel reads and writes — the
state, its derivative, the work arrays of :mod:`~drillctl._hybrid.layout`, the
tolerances, the output buffers and the event log — and names what its callers need:
the time, the status, the counters, the held torque, the abort flag, the event log as a
structured array of :data:`drillctl.codes.EVENT_DTYPE` and the output samples.  Callers
(:class:`drillctl.simulate.SegmentSimulator`) never index the kernel's layout.

:func:`warm_up` compiles (or loads from the numba cache, without numba's compiler
set-up: :func:`~drillctl._hybrid.jit.load_cached`) a kernel on a tiny workspace, so that
nothing timed afterwards pays for compilation.
"""

from __future__ import annotations

import logging
import math
from typing import Any, NamedTuple

import numpy as np

from ..codes import (
    BIT_UNSET,
    EVENT_DTYPE,
    EVENT_FIELDS,
    N_EF,
    ST_INTERRUPTED,
    ST_RUNNING,
    BitMode,
    Status,
)
from ..dynamics import N_P, P_BC, P_J, P_M
from . import linear_law as _linear_law
from .jit import load_cached
from .layout import (
    N_OPT,
    N_WI,
    N_WS,
    NX,
    O_ENTRY_SPEED,
    O_EVENT_TOL,
    O_MAX_EVENTS,
    O_MAX_REPEAT,
    O_MAX_STEP,
    O_MAX_STEPS,
    O_RESTART,
    O_S_TOL,
    O_SAMPLED,
    WI_ABORT,
    WI_BIT,
    WI_FVALID,
    WI_MODE,
    WI_NEV,
    WI_NFEV,
    WI_NIMP,
    WI_NOUT,
    WI_NREJ,
    WI_NSTEP,
    WI_STATUS,
    WS_H,
    WS_T,
    WS_TLAST,
    WS_U,
)
from .loop import advance as _advance

_log = logging.getLogger("drillctl")

MAX_EVENT_REPEATS = 50
"""Events in a row, each within ~1e3 ulp of the previous one, before a run ends with
``EVENT_LOOP`` (a Zeno accumulation that sustained contact did not catch)."""

EVENT_ROWS = 256
"""Rows of the event log at the start (it doubles when full)."""


class Samples(NamedTuple):
    """Output samples of a run so far (copies)."""

    time: np.ndarray
    """(n,) s."""
    states: np.ndarray
    """(nx, n), in the order of ``PlantModel.state_labels()``."""
    contact_state: np.ndarray
    """(n,) int, :class:`drillctl.codes.ContactState`."""
    motor_torque: np.ndarray
    """(n,) N·m, the held torque at each sample."""
    bit_state: np.ndarray | None = None
    """(n,) int, :class:`drillctl.codes.BitMode` under a friction law; None for the
    paper's law (no bit mode)."""


class Workspace:
    """The arrays of one hybrid integration, and the kernel calls that use them.

    Parameters
    ----------
    state : array_like, shape (nx,)
        Initial plant state (``PlantModel.state_labels()``: nx = 8 for the lumped
        string, 8 + 2 (N − 1) for N pipe elements); the integration starts at t = 0 in
        free flight.
    packed : ndarray, shape (N_P,)
        :attr:`drillctl.dynamics.PlantModel.packed`.
    atol, rtol : ndarray, shape (nx,)
        Per-state absolute and relative tolerances of the error norm.
    output_times : ndarray, shape (n,)
        Increasing times (s) at which the state is sampled from the dense output.
    max_steps, max_events : int
        Budgets: the run ends with ``MAX_STEPS`` / ``MAX_EVENTS``.
    contact_entry_speed : float
        Impacts slower than this (m/s) may turn into sustained contact.
    event_tol : float
        Time tolerance of event location (s).
    restart_offset : float
        Relative inset of the restart inside the clearance after an impact or when
        leaving the wall.
    slip_tol : float
        Sliding speeds below this (m/s) count as rolling at contact entry.
    max_step : float
        Largest step (s); ``inf`` for none.
    max_event_repeats : int
        See :data:`MAX_EVENT_REPEATS`.
    event_rows : int
        Initial rows of the event log (it grows by doubling).
    pipe : (float, float) or None
        :attr:`drillctl.dynamics.PlantModel.pipe_values`, (J_e, c_e) of a distributed
        pipe's nodes; None for the lumped string (then nx = 8).
    bit : (float, float, float, float) or None
        :attr:`drillctl.dynamics.PlantModel.bit_values` of a friction bit law; None for
        the paper's law.  The bit's initial mode is found from the state (its direction,
        or at rest stuck if the static limit holds it).
    sampled : bool
        A closed loop, advanced from one controller sample to the next: an output sample
        at the end of a step is the step's end state rather than the interpolant there,
        which spares a step ending on a sample the three dense-output stages when the
        wall is out of reach (open loop: False, the interpolant everywhere).

    Notes
    -----
    :attr:`state` is the kernel's own array, updated in place by :meth:`advance`.
    """

    def __init__(
        self,
        state: np.ndarray,
        packed: np.ndarray,
        *,
        atol: np.ndarray,
        rtol: np.ndarray,
        output_times: np.ndarray,
        max_steps: int,
        max_events: int,
        contact_entry_speed: float,
        event_tol: float,
        restart_offset: float,
        slip_tol: float,
        max_step: float,
        max_event_repeats: int = MAX_EVENT_REPEATS,
        event_rows: int = EVENT_ROWS,
        pipe: tuple[float, float] | None = None,
        bit: tuple[float, float, float, float] | None = None,
        sampled: bool = False,
    ) -> None:
        self.state = np.array(state, dtype=np.float64)
        """The plant state (nx,) at :attr:`t`, the kernel's array (copy it to keep it)."""
        nx = self.state.shape[0] if self.state.ndim == 1 else -1
        if pipe is None and self.state.shape != (NX,):
            raise ValueError(f"state of shape {self.state.shape}: expected ({NX},)")
        if pipe is not None and not (nx > NX and (nx - NX) % 2 == 0):
            raise ValueError(
                f"state of shape {self.state.shape} with a pipe: expected (8 + 2 (N - 1),)"
            )
        self._packed = packed
        self._f = np.zeros(nx)
        self._ws = np.zeros(N_WS)
        self._ws[WS_TLAST] = -math.inf
        self._wi = np.zeros(N_WI, dtype=np.int64)
        self._wi[WI_BIT] = BIT_UNSET
        opt = np.zeros(N_OPT)
        opt[O_MAX_STEPS] = max_steps
        opt[O_MAX_EVENTS] = max_events
        opt[O_ENTRY_SPEED] = contact_entry_speed
        opt[O_EVENT_TOL] = event_tol
        opt[O_RESTART] = restart_offset
        opt[O_S_TOL] = slip_tol
        opt[O_MAX_STEP] = max_step
        opt[O_MAX_REPEAT] = max_event_repeats
        opt[O_SAMPLED] = 1.0 if sampled else 0.0
        self._opt = opt
        self._atol = np.ascontiguousarray(atol, dtype=np.float64)
        self._rtol = np.ascontiguousarray(rtol, dtype=np.float64)
        self._out_t = np.ascontiguousarray(output_times, dtype=np.float64)
        n = self._out_t.shape[0]
        self._out_y = np.full((n, nx), np.nan)
        self._out_mode = np.zeros(n, dtype=np.int64)
        self._out_u = np.full(n, np.nan)
        self._ev = np.empty((max(int(event_rows), 1), N_EF))
        # the kernel's arguments before the event log, in its order (one tuple: a Python
        # closed loop calls advance once per sample)
        self._args = (
            self.state, self._f, self._ws, self._wi, self._packed, self._opt, self._atol,
            self._rtol, self._out_t, self._out_y, self._out_mode, self._out_u,
        )  # fmt: skip
        # what the kernel is specialised for (loop.py): the pipe with its stage scratch,
        # the friction law and its per-sample bit mode
        self._friction = bit is not None
        self._out_bit = np.zeros(n if bit is not None else 0, dtype=np.int64)
        self._plant = (
            None if pipe is None else (float(pipe[0]), float(pipe[1]), np.zeros((3, nx))),
            None if bit is None else tuple(float(v) for v in bit),
            self._out_bit,
        )

    # ------------------------------------------------------------------ state of the run
    @property
    def t(self) -> float:
        """Time (s) integrated to; while :meth:`advance` runs in another thread, the
        start of its current step."""
        return float(self._ws[WS_T])

    @property
    def status_code(self) -> int:
        """``codes.ST_RUNNING`` (0) while the run may go on, else a :class:`Status` code."""
        return int(self._wi[WI_STATUS])

    @property
    def running(self) -> bool:
        """True until the kernel has stopped the run (a guard, or an interruption)."""
        return int(self._wi[WI_STATUS]) == ST_RUNNING

    @property
    def status(self) -> Status | None:
        """How the kernel stopped the run, or None while it may go on."""
        code = self.status_code
        return None if code == ST_RUNNING else Status.from_code(code)

    @property
    def contact_state(self) -> int:
        """Current contact state (:class:`drillctl.codes.ContactState`)."""
        return int(self._wi[WI_MODE])

    @property
    def bit_state(self) -> BitMode | None:
        """Current bit mode under a friction law; None for the paper's law, or before the
        first :meth:`advance` (the kernel finds it from the initial state)."""
        code = int(self._wi[WI_BIT])
        return None if not self._friction or code == BIT_UNSET else BitMode(code)

    @property
    def torque(self) -> float:
        """Held motor torque (N·m)."""
        return float(self._ws[WS_U])

    def set_torque(self, torque: float) -> None:
        """Hold the motor torque ``torque`` (N·m) from now on.

        Not checked here: a NaN reaches the kernel, which ends the run with
        ``NONFINITE`` (callers refuse it with its name first).
        """
        if torque != self._ws[WS_U]:
            self._ws[WS_U] = torque
            self._wi[WI_FVALID] = 0  # the derivative at the state changes with it

    @property
    def step_size(self) -> float:
        """Proposed next step (s); 0 lets the kernel choose one (Hairer's initial step)."""
        return float(self._ws[WS_H])

    @step_size.setter
    def step_size(self, h: float) -> None:
        self._ws[WS_H] = h

    @property
    def counters(self) -> dict[str, int]:
        """Right-hand-side evaluations, accepted and rejected steps, impacts, events."""
        wi = self._wi
        return {
            "rhs_evaluations": int(wi[WI_NFEV]),
            "steps": int(wi[WI_NSTEP]),
            "rejected_steps": int(wi[WI_NREJ]),
            "impacts_total": int(wi[WI_NIMP]),
            "events_total": int(wi[WI_NEV]),
        }

    def request_abort(self) -> None:
        """Ask a running :meth:`advance` (in another thread) to stop before its next
        step; the run then ends with ``INTERRUPTED``, everything integrated kept."""
        self._wi[WI_ABORT] = 1

    def mark_interrupted(self) -> None:
        """End the run with ``INTERRUPTED`` (an interruption between kernel calls)."""
        self._wi[WI_STATUS] = ST_INTERRUPTED

    # ------------------------------------------------------------------ outputs
    @property
    def n_events(self) -> int:
        """Events logged so far."""
        return int(self._wi[WI_NEV])

    def event_log(self) -> np.ndarray:
        """The events so far as a structured array of :data:`~drillctl.codes.EVENT_DTYPE`."""
        n = self.n_events
        events = np.zeros(n, dtype=EVENT_DTYPE)
        for j, name in enumerate(EVENT_FIELDS):
            events[name] = self._ev[:n, j]
        return events

    @property
    def n_samples(self) -> int:
        """Output samples written so far."""
        return int(self._wi[WI_NOUT])

    def samples(self) -> Samples:
        """Copies of the output samples written so far."""
        n = self.n_samples
        return Samples(
            self._out_t[:n].copy(),
            self._out_y[:n].T.copy(),
            self._out_mode[:n].copy(),
            self._out_u[:n].copy(),
            self._out_bit[:n].copy() if self._friction else None,
        )

    # ------------------------------------------------------------------ kernel calls
    _load_first = False
    """Set by :func:`warm_up`: load each kernel from the cache without numba's compiler
    set-up (:func:`~drillctl._hybrid.jit.load_cached`) before calling it."""

    def _call(self, kernel: Any, *args: Any) -> Any:
        if self._load_first and not load_cached(kernel, args):
            # not in the cache: this call compiles it (numba then caches it)
            kind = [k for k, on in (("distributed pipe", self._plant[0] is not None),
                                    ("friction bit", self._friction)) if on]  # fmt: skip
            _log.warning(
                "drillctl: compiling the %s kernel%s once (numba caches it; about a minute "
                "on 2 cores)", getattr(kernel, "__name__", "hybrid"),
                f" for the {' and '.join(kind)}" if kind else "",
            )  # fmt: skip
        return kernel(*args)

    def advance(self, t_stop: float) -> None:
        """Integrate to ``t_stop`` (s) with the torque held
        (:func:`~drillctl._hybrid.loop.advance`).

        Releases the GIL: may run in a worker thread while the caller watches :attr:`t`
        and calls :meth:`request_abort`.
        """
        self._ev = self._call(_advance, *self._args, self._ev, float(t_stop), *self._plant)

    def run_linear_law(
        self,
        sample_times: np.ndarray,
        *,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        D: np.ndarray,
        L: np.ndarray,
        z: np.ndarray,
        u_max: float,
        du_max: float,
        u_offset: float,
        sample_time: float,
        noise: np.ndarray,
        bias: np.ndarray,
        quantization: np.ndarray,
        delay: int,
        measured: np.ndarray,
        torque_log: np.ndarray,
    ) -> None:
        """Run a linear control law sampled at ``sample_times`` inside the kernel
        (:func:`~drillctl._hybrid.linear_law.run_linear_law`).

        ``A`` … ``L``, ``u_max``, ``du_max``, ``u_offset``, ``sample_time`` are the
        law's (:class:`~drillctl.controllers.base.LinearLaw`), ``z`` its state (updated
        in place); ``noise`` (n, 2), ``bias``, ``quantization`` (2,) and ``delay``
        (samples) the measurement's.  Writes the measured channels of each sample to
        ``measured`` (n, 2) and the commanded torque to ``torque_log`` (n,).
        """
        self._ev = self._call(
            _linear_law.run_linear_law, *self._args, self._ev, sample_times, A, B, C, D, L, z,
            float(u_max), float(du_max), float(u_offset), float(sample_time), noise, bias,
            quantization, int(delay), measured, torque_log, *self._plant,
        )  # fmt: skip

    def run_mpc_law(
        self,
        sample_times: np.ndarray,
        *,
        law: tuple[np.ndarray, ...],
        state: tuple[np.ndarray, np.ndarray, np.ndarray],
        noise: np.ndarray,
        bias: np.ndarray,
        quantization: np.ndarray,
        delay: int,
        measured: np.ndarray,
        torque_log: np.ndarray,
        status_log: np.ndarray,
        iteration_log: np.ndarray,
    ) -> None:
        """Run the compiled MPC law sampled at ``sample_times`` inside the kernel
        (:func:`~drillctl._hybrid.mpc_law.run_mpc_law`).

        ``law`` and ``state = (z, U, sc)`` as ``MPCController.compiled_law()`` gives them
        (the state is updated in place); the measurement arguments and logs as for
        :meth:`run_linear_law`, plus each sample's QP status code and iteration count
        (``status_log``, ``iteration_log``, int64 (n,)).
        """
        from . import mpc_law as _mpc_law

        z, U, sc = state
        self._ev = self._call(
            _mpc_law.run_mpc_law, *self._args, self._ev, sample_times, law, z, U, sc, noise,
            bias, quantization, int(delay), measured, torque_log, status_log, iteration_log,
            *self._plant,
        )  # fmt: skip


def _dummy_mpc_law() -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """A one-move MPC law with the argument types of every real one (for :func:`warm_up`)."""
    e = np.eye
    law = (e(4), np.zeros(4), np.zeros((2, 4)), np.zeros((4, 2)), np.zeros((3, 2)),
           np.zeros(4), np.zeros(4), np.zeros((1, 3)), np.zeros(3), e(1), np.ones((1, 2)),
           np.zeros((1, 3)), np.zeros((1, 3)), np.array([1.0, 1.0, 10.0, 0.0]))  # fmt: skip
    return law, (np.zeros(4), np.zeros(1), np.zeros(2))


# --------------------------------------------------------------------------- warm-up
KERNELS = ("advance", "linear_law", "mpc_law")
"""The kernels :func:`warm_up` knows (the entry points with a cache entry); the install
compiles each of them (``hatch_build.py``, the paper's lumped string)."""

_WARM: set[tuple[str, bool, bool]] = set()


def warm_up(which: str = "advance", *, pipe: bool = False, friction: bool = False) -> None:
    """Compile (or load from the cache) a kernel before anything is timed.

    ``which`` is ``"advance"``, ``"linear_law"`` or ``"mpc_law"`` (the compiled MPC's
    closed loop and its Python-called sample, ``mpc_step``); ``pipe`` and ``friction`` choose the
    specialisation (a distributed pipe, a friction bit law; the default is the paper's
    lumped string).  Runs a zero-length integration on a :class:`Workspace` (so with the
    argument types of every run of that kind); later calls pay no compilation.
    """
    key = (which, bool(pipe), bool(friction))
    if key in _WARM:
        return
    if which not in KERNELS:
        raise ValueError(f"which = {which!r}: expected one of {KERNELS}")
    p = np.zeros(N_P)
    p[P_M] = p[P_J] = p[P_BC] = 1.0
    p.flags.writeable = False  # PlantModel.packed is read-only: compile that signature
    nx = NX + 2 if pipe else NX
    state = np.zeros(nx)
    state[0] = 1e-3
    tol = np.ones(nx)
    work = Workspace(
        state, p, atol=tol, rtol=tol, output_times=np.zeros(0), max_steps=0, max_events=0,
        contact_entry_speed=0.0, event_tol=0.0, restart_offset=0.0, slip_tol=0.0, max_step=0.0,
        pipe=(1.0, 0.0) if pipe else None, bit=(1.0, 1.0, 0.0, 0.0) if friction else None,
    )  # fmt: skip
    work._load_first = True
    if which == "advance":
        work.advance(0.0)
    elif which == "mpc_law":
        from .mpc_law import mpc_step, new_mpc_work

        law, mpc_state = _dummy_mpc_law()
        work.run_mpc_law(
            np.zeros(1), law=law, state=mpc_state, noise=np.zeros((1, 2)), bias=np.zeros(2),
            quantization=np.zeros(2), delay=0, measured=np.zeros((1, 2)),
            torque_log=np.zeros(1), status_log=np.zeros(1, np.int64),
            iteration_log=np.zeros(1, np.int64),
        )  # fmt: skip
        if not (pipe or friction):  # the Python-called sample has one specialisation
            args = (law, *mpc_state, np.zeros(4), 0.0, new_mpc_work(1, 2))
            if work._load_first:
                load_cached(mpc_step, args)
            mpc_step(*args)
    else:
        work.run_linear_law(
            np.zeros(1), A=np.zeros((1, 1)), B=np.zeros((1, 5)), C=np.zeros(1), D=np.zeros(5),
            L=np.zeros(1), z=np.zeros(1), u_max=1.0, du_max=1.0, u_offset=0.0, sample_time=1.0,
            noise=np.zeros((1, 2)), bias=np.zeros(2), quantization=np.zeros(2), delay=0,
            measured=np.zeros((1, 2)), torque_log=np.zeros(1),
        )  # fmt: skip
    _WARM.add(key)
