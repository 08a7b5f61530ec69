"""MPC solve time per step against the sample time, with baselines from the same run.

Run as a script (nothing is asserted; the machine's load changes absolute numbers,
the ratios less so)::

    python benchmarks/bench_mpc.py [--steps 3000] [--solvers daqp,osqp,compiled]
                                   [--horizons 10,20,40] [--run-t-end 100] [--run-repeat 3]

Each case steps :class:`drillctl.controllers.MPCController` in closed loop with the
ZOH-sampled linear torsional model (the MPC's own prediction model), starting from
rest against the mean bit torque, so the torque and rate limits are active during
the first seconds and inactive afterwards.  Reported per case: median and 99th
percentile of the QP call (``mpc.stats``, wall time; for ``compiled`` the whole compiled
sample — estimator, targets and QP — called from Python) and of the whole ``step``
(estimator, targets, QP, bookkeeping), as times and as fractions of the 10 ms sample
time; and the step's thread CPU time, which leaves out the time the process was
descheduled — on a loaded machine the wall-time p99 is mostly that.
Baselines measured in the same run: the LQR law's ``step``
(:class:`drillctl.controllers.LQRController`, the same arithmetic the compiled loop
runs) and a dense ``numpy.linalg.solve`` of the unconstrained QP of the same size.
Target: median QP time < 2 ms.

Whole run (``--run-t-end`` s, 0 skips it): :func:`drillctl.simulate.simulate` of the
hybrid plant from rest at ω0 = 9 rad/s with the MPC on daqp (Python sample loop), the
MPC with ``solver = "compiled"`` (QP and law inside the compiled integrator) and the
LQR controller (its law inside the compiled integrator), best of ``--run-repeat`` runs
each after a warm-up run (numba compile, casadi plugin load), all in this process.
Reported: wall and process-CPU time of each, the ratios (each MPC / compiled LQR, daqp
MPC / compiled MPC), the daqp run split into the QP calls (``mpc.stats``), the
integration (``result.integration_seconds``) and the rest (estimator, targets, solver
status, the Python loop), the compiled run's QP iterations, and the largest difference
of the two MPC runs' torque commands (N·m).  Then the compiled MPC's sample alone
(``drillctl._hybrid.mpc_law.mpc_sample``, the estimator, targets and QP) replayed in a
numba loop over the compiled run's measurements, thread CPU per sample, best of
``--run-repeat`` (whole run, and after the first 2 s of constrained start-up), beside
the compiled LQR run's integration time per sample.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from drillctl.controllers import LQRController, MPCController, MPCOptions, sampled_plant
from drillctl.parameters import DrillstringParameters, DriveParameters
from drillctl.scenario import Scenario
from drillctl.simulate import simulate

T = 0.01


def _loop(step, n: int, params, drive) -> np.ndarray:  # type: ignore[no-untyped-def]
    P = sampled_plant(params, drive, T)
    A, B = np.asarray(P.A), np.asarray(P.B)
    k_T = params.lumped().k_T
    x = np.zeros(3)
    times = np.empty((2, n))
    for k in range(n):
        y = np.array([k_T * x[0], x[1], x[2], x[0]])
        c0, t0 = time.thread_time(), time.perf_counter()
        u = step(k * T, y, 9.0)
        times[:, k] = time.perf_counter() - t0, time.thread_time() - c0
        x = A @ x + B @ np.array([u, params.tob_mean])
    return times


def _pct(a: np.ndarray) -> dict[str, float]:
    return {"median_ms": float(np.median(a) * 1e3), "p99_ms": float(np.percentile(a, 99) * 1e3)}


def _whole_run(make, t_end: float, repeat: int, params, drive) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Best-of-``repeat`` wall and CPU time (s) of a closed-loop run, after a warm-up run."""
    simulate(params, Scenario(table_speed=9.0, t_end=1.0), drive=drive, controller=make())
    best: dict[str, float] = {}
    for _ in range(repeat):
        ctl = make()
        c0, t0 = time.process_time(), time.perf_counter()
        res = simulate(params, Scenario(table_speed=9.0, t_end=t_end), drive=drive, controller=ctl)
        row = {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0}
        row["integration_s"] = res.integration_seconds
        stats = getattr(ctl, "stats", None)
        if stats is not None and stats.solve_time:
            row["qp_s"] = float(np.sum(stats.solve_time))
            row["rest_s"] = row["wall_s"] - row["qp_s"] - row["integration_s"]
        if stats is not None:
            row.update({k: v for k, v in stats.summary().items() if "iterations" in k})
            row["n_failures"] = stats.n_failures
        if not best or row["cpu_s"] < best["cpu_s"]:
            best = row
            best["_u"] = res.controller_log["motor_torque"][:-1]  # type: ignore[assignment]
    return best


def _law_replay(params, drive, t_end: float, repeat: int) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Thread CPU (µs) per sample of the compiled MPC sample, replayed on the
    measurements of a compiled run (see the module docstring)."""
    from numba import njit

    from drillctl._hybrid.mpc_law import mpc_sample, mpc_scratch

    @njit
    def replay(law, z, U, sc, Y, r):  # type: ignore[no-untyped-def]
        work = mpc_scratch(U.shape[0], law[2].shape[0])
        acc = 0.0
        for k in range(Y.shape[0]):
            acc += mpc_sample(law, z, U, sc, Y[k], r, work)[0]
        return acc

    ctl = MPCController(params, drive, MPCOptions(solver="compiled"))
    res = simulate(params, Scenario(table_speed=9.0, t_end=t_end), drive=drive, controller=ctl)
    t = res.controller_log["time"][:-1]
    x = res.states[:, np.searchsorted(res.time, t)]
    meas = res.controller_log["measured"][:, :-1]
    Y = np.ascontiguousarray(np.vstack([meas[0], meas[1], x[5], x[6] - x[4]]).T)
    k0 = round(2.0 / T)
    best = {"law_us_per_sample": np.inf, "law_us_per_sample_after_2s": np.inf}
    for _ in range(max(repeat, 1) + 1):  # the first also compiles
        for key, rows in (("law_us_per_sample", Y), ("law_us_per_sample_after_2s", Y[k0:])):
            ctl.reset()
            law, (z, U, sc) = ctl.compiled_law()  # type: ignore[misc]
            c0 = time.thread_time()
            replay(law, z, U, sc, rows, 9.0)
            best[key] = min(best[key], (time.thread_time() - c0) / rows.shape[0] * 1e6)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--solvers", default="daqp,osqp,compiled")
    ap.add_argument("--horizons", default="10,20,40")
    ap.add_argument("--run-t-end", type=float, default=100.0, help="whole-run length (s); 0: skip")
    ap.add_argument("--run-repeat", type=int, default=3)
    args = ap.parse_args()
    params, drive = DrillstringParameters(), DriveParameters()
    n = args.steps

    lqr = LQRController(params, drive)
    lqr_times = _loop(lqr.step, n, params, drive)
    results: dict[str, dict] = {"baseline LQR law step": _pct(lqr_times[0])}

    for N in (int(h) for h in args.horizons.split(",")):
        rng = np.random.default_rng(0)
        M = rng.standard_normal((N, N))
        H = M @ M.T + N * np.eye(N)
        g = rng.standard_normal(N)
        ts = []
        for _ in range(n):
            t0 = time.perf_counter()
            np.linalg.solve(H, g)
            ts.append(time.perf_counter() - t0)
        results[f"baseline numpy solve N={N}"] = _pct(np.asarray(ts))
        for solver in args.solvers.split(","):
            mpc = MPCController(params, drive, MPCOptions(horizon=N, solver=solver))  # type: ignore[arg-type]
            step_times = _loop(mpc.step, n, params, drive)
            qp = np.asarray(mpc.stats.solve_time)
            row = {
                "qp": _pct(qp),
                "step": _pct(step_times[0]),
                "step_thread_cpu": _pct(step_times[1]),
                "qp_median_over_sample_time": float(np.median(qp) / T),
                "qp_p99_over_sample_time": float(np.percentile(qp, 99) / T),
                "step_median_over_lqr_step": float(
                    np.median(step_times[0]) / np.median(lqr_times[0])
                ),
                "failures": mpc.stats.n_failures,
                "prediction_samples": mpc.prediction_samples,
            }
            results[f"mpc {solver} N={N}"] = row
            print(
                f"mpc {solver:6s} N={N:3d}: QP median {row['qp']['median_ms']:.3f} ms, "
                f"p99 {row['qp']['p99_ms']:.3f} ms ({row['qp_median_over_sample_time']:.1%} / "
                f"{row['qp_p99_over_sample_time']:.1%} of T); step median "
                f"{row['step']['median_ms']:.3f} ms "
                f"= {row['step_median_over_lqr_step']:.0f}× LQR step; step thread-CPU p99 "
                f"{row['step_thread_cpu']['p99_ms']:.3f} ms",
                flush=True,
            )
    if args.run_t_end > 0:
        te, rep = args.run_t_end, args.run_repeat
        mpc_run = _whole_run(
            lambda: MPCController(params, drive, MPCOptions(solver="daqp")), te, rep, params, drive
        )
        cmpc_run = _whole_run(
            lambda: MPCController(params, drive, MPCOptions(solver="compiled")),
            te, rep, params, drive,
        )  # fmt: skip
        lqr_run = _whole_run(lambda: LQRController(params, drive), te, rep, params, drive)
        du = float(np.max(np.abs(mpc_run.pop("_u") - cmpc_run.pop("_u"))))  # type: ignore[operator]
        lqr_run.pop("_u")
        keys = ("wall_s", "cpu_s")
        ratio = {k: mpc_run[k] / lqr_run[k] for k in keys}
        cratio = {k: cmpc_run[k] / lqr_run[k] for k in keys}
        speedup = {k: mpc_run[k] / cmpc_run[k] for k in keys}
        results[f"whole run {te:g} s"] = {
            "mpc": mpc_run,
            "mpc_compiled": cmpc_run,
            "lqr_compiled": lqr_run,
            "mpc_over_lqr": ratio,
            "mpc_compiled_over_lqr": cratio,
            "mpc_over_mpc_compiled": speedup,
            "max_torque_difference_Nm": du,
        }
        print(
            f"whole {te:g}-s run: MPC/daqp {mpc_run['wall_s']:.3f} s wall "
            f"({mpc_run['cpu_s']:.3f} s CPU; QP {mpc_run['qp_s']:.3f} s, integration "
            f"{mpc_run['integration_s']:.3f} s, rest {mpc_run['rest_s']:.3f} s), compiled MPC "
            f"{cmpc_run['wall_s']:.3f} s wall ({cmpc_run['cpu_s']:.3f} s CPU, QP iterations "
            f"median {cmpc_run['qp_iterations_median']:g}, max {cmpc_run['qp_iterations_max']}), "
            f"compiled LQR {lqr_run['wall_s']:.3f} s wall ({lqr_run['cpu_s']:.3f} s CPU)\n"
            f"  MPC/daqp / LQR = {ratio['wall_s']:.1f} (wall), {ratio['cpu_s']:.1f} (CPU); "
            f"compiled MPC / LQR = {cratio['wall_s']:.2f} (wall), {cratio['cpu_s']:.2f} (CPU); "
            f"MPC/daqp / compiled MPC = {speedup['wall_s']:.1f} (wall), "
            f"{speedup['cpu_s']:.1f} (CPU); largest torque difference {du:.3g} N·m",
            flush=True,
        )
        law = _law_replay(params, drive, te, rep)
        n_samples = round(te / T)
        law["lqr_integration_us_per_sample"] = lqr_run["integration_s"] / n_samples * 1e6
        results[f"whole run {te:g} s"]["compiled_mpc_sample"] = law
        print(
            f"  compiled MPC sample (replayed, thread CPU): {law['law_us_per_sample']:.2f} µs "
            f"per sample over the run, {law['law_us_per_sample_after_2s']:.2f} µs after 2 s; "
            f"LQR run's integration {law['lqr_integration_us_per_sample']:.2f} µs per sample",
            flush=True,
        )
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
