"""Linear MPC of the drive torque (casadi QP), with the bit torque as an estimated disturbance.

Prediction model
    The ZOH-sampled driven torsional model (:func:`.lqr.sampled_design_model`),
    states ``x = [θ, ω_d, ω]`` (twist, drive speed, bit speed), ``x⁺ = A x + B_u u + B_d d``
    with the bit torque ``d`` (N·m) constant over the horizon.

Disturbance estimate (offset-free MPC)
    A steady-state Kalman filter on the augmented model ``[x; d]`` (``d⁺ = d``,
    :func:`control.dlqe`), fed either by ``y[1:4]`` (``estimator = "state"``: drive
    speed, bit speed, twist — true values or an observer's) or by ``y[0:2]``
    (``estimator = "output"``: surface torque ``k_T θ`` and drive speed, what the rig
    measures; the augmented pair is observable from them).

Targets
    The steady state at the reference speed ``r`` and the estimated ``d̂``:
    ``(A − I) x_s + B_u u_s + B_d d̂ = 0`` with ``ω_d = r``; linear in ``(r, d̂)``.

Problem (one QP per sample, built once)
    ``min Σ_{k<N_f} δx_k' Q δx_k + R δu_k² + δx_{N_f}' P δx_{N_f}`` over the moves,
    with ``δ = · − target``, subject to ``|u_k| ≤ u_max`` and ``|u_k − u_{k−1}| ≤ du_max T``
    (``u_{−1}`` the last command).  ``P`` is the Riccati solution of the same ``(A, B_u,
    Q, R)``.  Move blocking: the first of the N moves lasts one sample, the others
    ``move_block`` samples each, so the prediction spans ``N_f = 1 + (N − 1) move_block``
    samples (default 20 moves, 10 samples: 1.9 s, half a torsional period) at the cost
    of a 20-variable QP.  Without blocking (``move_block = 1``) and without active
    constraints the first move equals the LQR law ``u_s − K δx_0`` for any horizon
    (the test suite checks it).  A short unblocked horizon (0.2 s) is not enough: with
    the torque limit active the saturated loop pumps the pipe mode and diverges,
    which the blocked default does not (``tests/test_controllers_mpc.py``).

    The states are condensed out: the QP has N variables, a fixed Hessian, N bounds
    and N rate constraints, warm-started with the shifted previous solution.

Solvers (``MPCOptions.solver``)
    ``"compiled"`` (default): drillctl's primal active-set solver in the numba kernel
    (:mod:`drillctl._hybrid.qp`; exact minimum of its final working set, the same as
    daqp's to rounding), and the whole sample — estimator, targets, QP, fallback,
    clip — in :mod:`drillctl._hybrid.mpc_law`.  :func:`~drillctl.simulate.simulate`
    then runs the closed loop inside the compiled integrator (:meth:`compiled_law`),
    the commands bit for bit those of stepping :meth:`step` from Python; the first
    sample's least-squares start uses the pseudo-inverse of the measured rows.

    A casadi ``conic`` (plugin ``daqp``, a dual active-set solver; ``osqp`` and
    ``qpoases`` — qpOASES prints its licence banner once when the plugin loads),
    stepped from Python, called with the shifted previous solution as the initial
    guess (used by the plugins that warm start).  It is evaluated through a casadi
    ``FunctionBuffer`` bound to preallocated arrays (``H`` and ``A`` written once): a
    dict call would convert every argument to a ``DM`` and back, several times the cost
    of the solve (``benchmarks/bench_mpc.py``).

Each step records the solver status in :attr:`MPCController.stats` (and its wall time
when stepped from Python, the active-set iterations of the compiled solver);
``last_status`` holds the latest status.  If the solver fails (for the compiled solver:
its iteration limit ``max_iterations``) the command falls back to the LQR law clipped
to the limits (and the failure is recorded).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..codes import MEASUREMENT_LABELS
from ..errors import DataError, SolverError, bad_value
from ..parameters import DrillstringParameters, DriveParameters, LumpedParameters
from .lqr import LQRWeights, sampled_design_model
from .softspeed import design_lumped

if TYPE_CHECKING:  # pragma: no cover
    import control

__all__ = ["MPC_SOLVERS", "MPCController", "MPCOptions", "MPCStats"]

MPC_SOLVERS = ("daqp", "osqp", "qpoases", "compiled")
"""QP solvers the MPC accepts: casadi ``conic`` plugins (all ship with the casadi 3.8
wheels) and ``"compiled"``, drillctl's own active-set solver inside the numba kernel
(:mod:`drillctl._hybrid.qp`), with which the whole closed loop runs compiled."""


MPC_WEIGHT_KEYS = tuple(
    f.name for f in fields(LQRWeights) if f.name not in ("integral_scale", "tracking_time")
)
"""The :class:`~.lqr.LQRWeights` scales that ``[controller.mpc]`` sets: the MPC has no
integral state (its disturbance estimate removes the offset) and no anti-windup (the QP
holds the limits), so ``integral_scale`` and ``tracking_time`` do not apply."""


@dataclass(frozen=True, slots=True, kw_only=True)
class MPCOptions:
    """Options of the MPC (``[controller.mpc]``).

    Parameters
    ----------
    horizon : int
        N, number of moves (decision variables) of the QP.
    move_block : int
        Samples each move after the first is held for (move blocking): the
        prediction covers ``1 + (N − 1) move_block`` samples.  1: plain MPC, one move
        per sample.
    solver : {"daqp", "osqp", "qpoases", "compiled"}
        casadi conic plugin, or ``"compiled"``: the QP solved by drillctl's primal
        active-set solver in the numba kernel (:mod:`drillctl._hybrid.qp`, the same
        minimum as daqp to rounding), and :func:`~drillctl.simulate.simulate` runs the
        whole closed loop compiled (no observer in the loop, true bit speed and twist).
    max_iterations : int
        Iteration limit of the ``"compiled"`` solver per QP (each iteration adds or
        drops one constraint; the 40 constraints of the default problem take ≤ 60 from a
        cold start).  At the limit the sample falls back to the LQR law clipped to the
        limits and the status says so.
    estimator : {"state", "output"}
        Measurements of the disturbance estimator (see module docstring).
    weights : LQRWeights
        Bryson scales of Q and R (the integral scale is not used).
    process_noise_torque : float
        Standard deviation (N·m) of the random-walk bit torque per sample in the
        estimator: larger values track bit-torque changes faster.  The default is
        deliberately slow: the angle-periodic part ``T_f sin nφ`` of the bit torque
        varies at ``n ω`` (27 rad/s at 9 rad/s), and an estimate that follows it moves
        the targets so fast that the torque limits are hit every cycle (for Table 1
        the stick–slip SSI was 0.04, 0.09 and 0.89 with 1, 20 and 200 N·m).
    measurement_noise : tuple of float
        Standard deviations of (surface torque N·m, drive speed rad/s, bit speed rad/s,
        twist rad) assumed by the estimator.
    """

    horizon: int = 20
    move_block: int = 10
    solver: Literal["daqp", "osqp", "qpoases", "compiled"] = "compiled"
    estimator: Literal["state", "output"] = "state"
    weights: LQRWeights = field(default_factory=LQRWeights)
    process_noise_torque: float = 1.0
    measurement_noise: tuple[float, float, float, float] = (50.0, 0.01, 0.01, 0.001)
    max_iterations: int = 200

    def __post_init__(self) -> None:
        if not isinstance(self.horizon, int) or isinstance(self.horizon, bool) or self.horizon < 1:
            raise bad_value("horizon", self.horizon, "a whole number of moves >= 1")
        mb = self.move_block
        if not isinstance(mb, int) or isinstance(mb, bool) or mb < 1:
            raise bad_value("move_block", mb, "a whole number of samples >= 1")
        if self.solver not in MPC_SOLVERS:
            raise bad_value("solver", self.solver, f"one of {MPC_SOLVERS}")
        mi = self.max_iterations
        if not isinstance(mi, int) or isinstance(mi, bool) or mi < 1:
            raise bad_value("max_iterations", mi, "a whole number of QP iterations >= 1")
        if self.estimator not in ("state", "output"):
            raise bad_value("estimator", self.estimator, "'state' (y[1:4]) or 'output' (y[0:2])")
        if not isinstance(self.weights, LQRWeights):
            raise bad_value("weights", self.weights, "an LQRWeights")
        q = self.process_noise_torque
        if not isinstance(q, int | float) or isinstance(q, bool) or not math.isfinite(q) or q <= 0:
            raise bad_value("process_noise_torque", q, "a standard deviation > 0 N·m")
        mn = tuple(self.measurement_noise)
        if len(mn) != 4 or not all(
            isinstance(v, int | float) and math.isfinite(v) and v > 0 for v in mn
        ):
            raise bad_value(
                "measurement_noise",
                self.measurement_noise,
                "four standard deviations > 0 (N·m, rad/s, rad/s, rad)",
            )
        object.__setattr__(self, "measurement_noise", tuple(float(v) for v in mn))


@dataclass(slots=True)
class MPCStats:
    """Per-step solver record of an :class:`MPCController` (since the last ``reset``)."""

    solve_time: list[float] = field(default_factory=list)  # s, wall time of each QP evaluation
    status: list[str] = field(default_factory=list)
    success: list[bool] = field(default_factory=list)
    iterations: list[int] = field(default_factory=list)  # of the "compiled" solver
    """Active-set iterations of each QP (``solver = "compiled"``; empty otherwise).  In
    the compiled closed loop no per-solve time is taken (``solve_time`` stays empty;
    the run's ``integration_seconds`` holds the QPs)."""

    @property
    def n_solves(self) -> int:
        return len(self.status)

    @property
    def n_failures(self) -> int:
        return int(sum(not s for s in self.success))

    def summary(self) -> dict[str, float | int]:
        """``n_solves``, ``n_failures``, solve time ``median``, ``p99``, ``max`` (s) when
        timed, QP iterations ``median``, ``max`` when counted (the compiled solver)."""
        out: dict[str, float | int] = {"n_solves": self.n_solves, "n_failures": self.n_failures}
        t = np.asarray(self.solve_time, dtype=float)
        if t.size:
            out["solve_time_median"] = float(np.median(t))
            out["solve_time_p99"] = float(np.percentile(t, 99))
            out["solve_time_max"] = float(t.max())
        if self.iterations:
            it = np.asarray(self.iterations)
            out["qp_iterations_median"] = float(np.median(it))
            out["qp_iterations_max"] = int(it.max())
        return out


class MPCController:
    """Linear MPC with constraints on the motor torque and its rate (see module docstring).

    Parameters
    ----------
    params : DrillstringParameters or LumpedParameters
    drive : DriveParameters
        Inertia and loss of the model; ``max_torque``, ``max_torque_rate`` are the
        constraints.
    options : MPCOptions, optional
    sample_time : float
        ``T`` (s), the controller period and the prediction step.
    """

    def __init__(
        self,
        params: DrillstringParameters | LumpedParameters,
        drive: DriveParameters,
        options: MPCOptions | None = None,
        *,
        sample_time: float = 0.01,
    ) -> None:
        import control

        self.options = opts = options or MPCOptions()
        if not sample_time > 0:
            raise bad_value("sample_time", sample_time, "> 0 s")
        self.sample_time = T = float(sample_time)
        self.drive = drive
        lumped = design_lumped(params)
        self.u_max = float(drive.max_torque)
        self.du_max = float(drive.max_torque_rate) * T
        A, Bu, Bd = sampled_design_model(lumped, drive, T)
        self.A, self.Bu, self.Bd = A, Bu, Bd
        n = 3
        w = opts.weights
        Q = w.state_weight(integral=False)
        R = w.torque_weight
        K, P, _ = control.dlqr(A, Bu.reshape(-1, 1), Q, np.array([[R]]))
        self.K = np.asarray(K, dtype=float).ravel()
        self.P = np.asarray(P, dtype=float)
        self.Q, self.R = Q, R

        # Targets: M [x_s; u_s] = [−B_d d; r]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n] = A - np.eye(n)
        M[:n, n] = Bu
        M[n, 1] = 1.0
        Minv = np.linalg.inv(M)
        self._target_r = Minv[:, n].copy()  # per unit r
        self._target_d = -Minv[:, :n] @ Bd  # per unit d

        # Condensed prediction over Nf fine samples: δx_k = A^k δx_0 + Σ_j A^{k−1−j} B δu_j.
        # Move blocking: move 0 lasts one sample, moves 1..N−1 last `move_block` samples
        # each, δu_fine = E δU.  With move_block = 1 this is plain MPC.
        N, m = opts.horizon, opts.move_block
        Nf = 1 + (N - 1) * m
        self.prediction_samples = Nf
        E = np.zeros((Nf, N))
        E[0, 0] = 1.0
        for j in range(1, N):
            E[1 + (j - 1) * m : 1 + j * m, j] = 1.0
        powers = [np.eye(n)]
        for _ in range(Nf):
            powers.append(A @ powers[-1])
        AB = [Ak @ Bu for Ak in powers]
        Phi = np.vstack(powers[1:])  # (Nf n, n)
        Gam = np.zeros((Nf * n, Nf))
        for k in range(Nf):  # block row k is δx_{k+1}
            for j in range(k + 1):
                Gam[k * n : (k + 1) * n, j] = AB[k - j]
        Qbar = np.kron(np.eye(Nf), Q)
        Qbar[-n:, -n:] = P
        GE = Gam @ E
        # casadi minimises ½ δU' H δU + g' δU; the cost is scaled by 1/R so that H is O(1).
        H = (GE.T @ Qbar @ GE) / R + E.T @ E
        self._H = 0.5 * (H + H.T)
        self._F = (GE.T @ Qbar @ Phi) / R  # g = F δx_0
        # rate constraints between consecutive moves (a move changes in one sample)
        self._Acon = np.eye(N) - np.eye(N, k=-1)
        self._compiled = opts.solver == "compiled"
        self._solver: Any = None if self._compiled else self._build_solver(N)

        # Estimator on z = [x; d]: z⁺ = Az z + Bz u, measurement rows of [τ_s, ω_d, ω, θ]
        Az = np.zeros((n + 1, n + 1))
        Az[:n, :n] = A
        Az[:n, n] = Bd
        Az[n, n] = 1.0
        Bz = np.concatenate([Bu, [0.0]])
        Cfull = np.array(
            [[lumped.k_T, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [1.0, 0, 0, 0]], dtype=float
        )
        rows = [1, 2, 3] if opts.estimator == "state" else [0, 1]
        self._meas_rows = rows
        Cz = Cfull[rows]
        Gz = np.zeros((n + 1, 1))
        Gz[n, 0] = 1.0
        Vn = np.diag(np.asarray(opts.measurement_noise)[rows] ** 2)
        # Predictor-corrector: x̂⁻ = Az x̂ + Bz u;  x̂ = x̂⁻ + Lk (y − Cz x̂⁻)
        Lk, _, _ = control.dlqe(Az, Gz, Cz, np.array([[opts.process_noise_torque**2]]), Vn)
        self._Az, self._Bz, self._Cz, self._Lk = Az, Bz, Cz, np.asarray(Lk, dtype=float)
        self._meas = slice(rows[0], rows[-1] + 1)  # the rows are consecutive: y[1:4] or y[0:2]
        if self._compiled:
            self._build_compiled_law()
        else:
            self._bind_qp_buffers()
        self.stats = MPCStats()
        self.reset()

    # ------------------------------------------------------------------ building
    def _build_solver(self, N: int) -> Any:
        import casadi as ca

        opts: dict[str, Any] = {"error_on_fail": False}
        if self.options.solver == "osqp":
            opts["osqp"] = {
                "verbose": False,
                "eps_abs": 1e-9,
                "eps_rel": 1e-9,
                "polish": False,  # polishing prints a line per solve even when not verbose
                "max_iter": 20000,
            }
            opts["warm_start_primal"] = True
            opts["warm_start_dual"] = True
        elif self.options.solver == "qpoases":
            opts.update({"printLevel": "none", "sparse": False})
        try:
            return ca.conic(
                "drillctl_mpc",
                self.options.solver,
                {"h": ca.DM(self._H).sparsity(), "a": ca.DM(self._Acon).sparsity()},
                opts,
            )
        except RuntimeError as exc:  # plugin missing or refusing the problem
            raise SolverError(
                f"casadi conic plugin {self.options.solver!r} could not be built: {exc}; "
                f"try solver = one of {MPC_SOLVERS}"
            ) from None

    def _build_compiled_law(self) -> None:
        """The arrays of the compiled law (:mod:`drillctl._hybrid.mpc_law`) and its work
        arrays.  The first sample's least-squares start is the pseudo-inverse of the
        measured rows (``lstsq`` of the casadi path, to rounding)."""
        import scipy.linalg

        from .._hybrid.jit import load_cached
        from .._hybrid.mpc_law import new_mpc_work
        from .._hybrid.qp import qp_factor

        L, V = qp_factor(self._H)
        CF = scipy.linalg.solve_triangular(L, self._F, lower=True)  # c = L⁻¹ F δx₀
        XF = -scipy.linalg.solve_triangular(L.T, CF, lower=False)  # −H⁻¹ F δx₀
        par = np.array(
            [self.u_max, self.du_max, float(self.options.max_iterations), self._meas_rows[0]]
        )
        c = np.ascontiguousarray
        self._law = tuple(
            c(a, dtype=float)
            for a in (
                self._Az, self._Bz, self._Cz, self._Lk, np.linalg.pinv(self._Cz[:, :3]),
                self._target_r, self._target_d, self._F, self.K, L, V, CF, XF, par,
            )
        )  # fmt: skip
        sizes = (self.options.horizon, len(self._meas_rows))
        load_cached(new_mpc_work, sizes)  # without numba's compiler set-up when cached
        self._work = new_mpc_work(*sizes)
        self._step_loaded = False

    def _bind_qp_buffers(self) -> None:
        """Preallocate the QP's inputs and outputs and bind them to a casadi FunctionBuffer.

        A call of the solver with a dict of numpy arrays converts every argument to a
        ``DM`` and every result back (≈ 0.2 ms per sample, several times the solve);
        the buffer evaluates on these arrays in place.  ``h`` and ``a`` are written once.
        Every array holds the nonzeros of its casadi input in column-major order.
        """
        import casadi as ca

        S = self._solver
        self._qp_in = {name: np.zeros(S.nnz_in(i)) for i, name in enumerate(S.name_in())}
        self._qp_out = {name: np.zeros(S.nnz_out(i)) for i, name in enumerate(S.name_out())}
        self._qp_in["h"][:] = np.asarray(ca.DM(self._H).nonzeros())
        self._qp_in["a"][:] = np.asarray(ca.DM(self._Acon).nonzeros())
        # rate bounds of moves 1..N−1 are constant; move 0's follow the last command
        self._qp_in["lba"][:] = -self.du_max
        self._qp_in["uba"][:] = self.du_max
        self._attach_qp_buffer()
        # per-sample work arrays of the estimator and targets
        self._zp = np.empty(4)
        self._zu = np.empty(4)
        self._innov = np.empty(len(self._meas_rows))
        self._corr = np.empty(4)
        self._s = np.empty(4)
        self._s_d = np.empty(4)
        self._dx0 = np.empty(3)

    def _attach_qp_buffer(self) -> None:
        """A FunctionBuffer of the solver evaluating on ``_qp_in`` / ``_qp_out``."""
        S = self._solver
        self._qp, self._qp_eval = S.buffer()
        for i, name in enumerate(S.name_in()):
            if self._qp_in[name].size:  # q, p (semidefinite cones) are empty
                self._qp.set_arg(i, self._qp_in[name].data)
        for i, name in enumerate(S.name_out()):
            self._qp.set_res(i, self._qp_out[name].data)

    def __getstate__(self) -> dict[str, Any]:
        # The buffer holds raw pointers into this object's arrays: not picklable, and a
        # copy must evaluate on its own arrays.  The casadi Function itself pickles.
        state = self.__dict__.copy()
        if not self._compiled:
            del state["_qp"], state["_qp_eval"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        if self._compiled:
            self._step_loaded = False  # another process: load the compiled sample there
        else:
            self._attach_qp_buffer()

    # ------------------------------------------------------------------ protocol
    def reset(self) -> None:
        """Back to rest: estimate zero, previous command zero, statistics cleared."""
        self._z = np.zeros(4)
        self._u = 0.0
        self._U = np.zeros(self.options.horizon)
        self._sc = np.zeros(2)  # compiled law: [previous command, started]
        self._lam_a = np.zeros(self.options.horizon)
        self._lam_x = np.zeros(self.options.horizon)
        self._started = False
        self.last_status = "not started"
        self.stats = MPCStats()

    def targets(self, r: float, d: float) -> tuple[np.ndarray, float]:
        """Steady state x_s (3,) and torque u_s (N·m) at speed r (rad/s) and bit torque d (N·m)."""
        s = self._target_r * r + self._target_d * d
        return s[:3], float(s[3])

    def estimate(self) -> np.ndarray:
        """Current estimate ``[θ, ω_d, ω, d]`` (rad, rad/s, rad/s, N·m)."""
        return self._z.copy()

    def _update_estimate(self, y: np.ndarray) -> None:
        if y.shape != (4,):
            raise DataError(
                f"y: expected {len(MEASUREMENT_LABELS)} measurements {MEASUREMENT_LABELS}, "
                f"found shape {y.shape}"
            )
        ymeas = y[self._meas]
        if not self._started:
            # First sample: states from the measurements (least squares), d from the
            # steady-state torque balance at the measured state.
            zc = np.linalg.lstsq(self._Cz[:, :3], ymeas, rcond=None)[0]
            self._z = np.concatenate([zc, [0.0]])
            self._started = True
            return
        # x̂⁻ = Az x̂ + Bz u;  x̂ = x̂⁻ + Lk (y − Cz x̂⁻), in preallocated arrays
        zp, innov = self._zp, self._innov
        np.matmul(self._Az, self._z, out=zp)
        np.multiply(self._Bz, self._u, out=self._zu)
        zp += self._zu
        np.matmul(self._Cz, zp, out=innov)
        np.subtract(ymeas, innov, out=innov)
        np.matmul(self._Lk, innov, out=self._corr)
        np.add(zp, self._corr, out=self._z)

    def step(self, t: float, y: np.ndarray, r: float) -> float:
        """One sample: update the estimate with y, solve the QP, return the motor torque (N·m)."""
        if self._compiled:
            return self._step_compiled(np.asarray(y, dtype=float), float(r))
        self._update_estimate(np.asarray(y, dtype=float))
        z, s, dx0, q = self._z, self._s, self._dx0, self._qp_in
        # targets (x_s, u_s) = s[:3], s[3] at (r, d̂), as in :meth:`targets`
        np.multiply(self._target_r, float(r), out=s)
        np.multiply(self._target_d, float(z[3]), out=self._s_d)
        s += self._s_d
        us = float(s[3])
        np.subtract(z[:3], s[:3], out=dx0)
        np.matmul(self._F, dx0, out=q["g"])
        lbx, ubx, x0 = q["lbx"], q["ubx"], q["x0"]
        lbx.fill(-self.u_max - us)
        ubx.fill(self.u_max - us)
        du_prev = self._u - us
        q["lba"][0] = du_prev - self.du_max
        q["uba"][0] = du_prev + self.du_max
        # shifted previous solution (in deviations at the current target) as warm start
        x0[:-1] = self._U[1:]
        x0[-1] = self._U[-1]
        x0 -= us
        np.clip(x0, lbx, ubx, out=x0)
        q["lam_x0"][:-1] = self._lam_x[1:]
        q["lam_a0"][:-1] = self._lam_a[1:]
        t0 = time.perf_counter()
        self._qp_eval()
        elapsed = time.perf_counter() - t0
        st = self._qp.stats()
        ok = bool(st.get("success", False))
        status = str(st.get("return_status", "unknown"))
        if status.lstrip("-").isdigit():  # daqp reports an exit code: add casadi's meaning
            status = f"{st.get('unified_return_status', 'unknown')} ({status})"
        self.stats.solve_time.append(elapsed)
        self.stats.status.append(status)
        self.stats.success.append(ok)
        self.last_status = status
        if ok:
            sol = self._qp_out
            np.add(sol["x"], us, out=self._U)
            self._lam_a[:] = sol["lam_a"]
            self._lam_x[:] = sol["lam_x"]
            u = float(self._U[0])
        else:
            u = us - float(self.K @ dx0)
            self._U.fill(u)
        # The QP enforces both limits; the clip only removes solver round-off.
        u = min(max(u, -self.u_max), self.u_max)
        u = min(max(u, self._u - self.du_max), self._u + self.du_max)
        self._u = u
        return u

    def _step_compiled(self, y: np.ndarray, r: float) -> float:
        from .._hybrid.jit import load_cached
        from .._hybrid.mpc_law import mpc_step

        if y.shape != (4,):
            raise DataError(
                f"y: expected {len(MEASUREMENT_LABELS)} measurements {MEASUREMENT_LABELS}, "
                f"found shape {y.shape}"
            )
        args = (self._law, self._z, self._U, self._sc, y, r, self._work)
        if not self._step_loaded:
            load_cached(mpc_step, args)
            self._step_loaded = True
        t0 = time.perf_counter()
        u, status, iterations = mpc_step(*args)
        self.stats.solve_time.append(time.perf_counter() - t0)
        self._record(np.array([status]), np.array([iterations]))
        self._u = u
        self._started = True
        return float(u)

    def _record(self, status: np.ndarray, iterations: np.ndarray) -> None:
        from .._hybrid.qp import QP_OPTIMAL, QP_STATUS_TEXT

        st = self.stats
        codes = status.tolist()
        st.status.extend(map(QP_STATUS_TEXT.__getitem__, codes))
        st.success.extend(c == QP_OPTIMAL for c in codes)
        st.iterations.extend(iterations.tolist())
        if status.size:
            self.last_status = st.status[-1]

    def compiled_law(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]] | None:
        """``(law, state)`` of the compiled law (:mod:`drillctl._hybrid.mpc_law`) when
        ``solver = "compiled"``, else None; ``state = (z, U, sc)`` are this controller's
        own arrays, which the compiled loop updates in place (after :meth:`reset`).
        :func:`~drillctl.simulate.simulate` then runs the whole closed loop compiled and
        records each sample's status with :meth:`record_compiled_run`."""
        if not self._compiled:
            return None
        return self._law, (self._z, self._U, self._sc)

    def record_compiled_run(self, status: np.ndarray, iterations: np.ndarray) -> None:
        """Add the QP status codes and iteration counts of the samples a compiled loop ran
        to :attr:`stats`, and take its last command as the previous one."""
        self._record(np.asarray(status), np.asarray(iterations))
        self._u = float(self._sc[0])
        self._started = bool(self._sc[1])

    def unconstrained_statespace(self) -> control.StateSpace:
        """The law with no constraint active, as a discrete python-control system.

        Inputs ``r`` and :data:`MEASUREMENT_LABELS`, output ``u`` (N·m); states the
        previous estimate ``[θ̂, ω̂_d, ω̂, d̂]`` and the previous command.  With the limits
        inactive the QP's first move is linear in the estimate, u = u_s − K_N (x̂ − x_s)
        with K_N the first row of H⁻¹F (the LQR gain without move blocking), and the
        estimator is the Kalman predictor–corrector: the whole law is LTI.  What it
        leaves out is the first sample's least-squares start and the constraints; it is
        what closed-loop poles and spillover of the MPC mean.
        """
        import control

        K = np.linalg.solve(self._H, self._F)[0]  # δU* = −H⁻¹ F δx0
        tx_r, tu_r = self._target_r[:3], self._target_r[3]
        tx_d, tu_d = self._target_d[:3], self._target_d[3]
        a_r = tu_r + K @ tx_r
        a_z = np.concatenate([-K, [tu_d + K @ tx_d]])
        n_w = 1 + len(MEASUREMENT_LABELS)
        Ly = np.zeros((4, n_w))  # the gain on w = [r, y]
        Ly[:, [1 + i for i in self._meas_rows]] = self._Lk
        Icorr = np.eye(4) - self._Lk @ self._Cz
        M1 = Icorr @ np.hstack([self._Az, self._Bz.reshape(-1, 1)])  # z_k from [z_{k−1}; u_{k−1}]
        Dz = Ly.copy()
        Du = a_z @ Dz
        Du[0] += a_r
        A = np.vstack([M1, a_z @ M1])
        B = np.vstack([Dz, Du])
        return control.ss(
            A, B, (a_z @ M1).reshape(1, -1), Du.reshape(1, -1), self.sample_time,
            inputs=["r", *MEASUREMENT_LABELS], outputs=["u"],
            states=["twist_hat", "drive_speed_hat", "bit_speed_hat", "bit_torque_hat", "u_prev"],
        )  # fmt: skip

    def lqr_command(self, y: np.ndarray, r: float) -> float:
        """The unconstrained LQR law ``u_s − K (x̂ − x_s)`` at the current estimate (no update).

        Deprecated (a ``DeprecationWarning``), to be removed: nothing in drillctl calls
        it, and :meth:`targets` and :attr:`K` give the same law; ``y`` was never read.
        """
        import warnings

        warnings.warn(
            "MPCController.lqr_command is deprecated and will be removed: compute "
            "us - K @ (x - xs) from MPCController.targets(r, d) and MPCController.K",
            DeprecationWarning,
            stacklevel=2,
        )
        x, d = self._z[:3], float(self._z[3])
        xs, us = self.targets(float(r), d)
        return us - float(self.K @ (x - xs))

    def __repr__(self) -> str:
        o = self.options
        return (
            f"MPCController(N={o.horizon}, solver={o.solver!r}, "
            f"estimator={o.estimator!r}, T={self.sample_time} s)"
        )
