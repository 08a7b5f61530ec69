"""The distributed pipe in the compiled kernel: N elements against the lumped string and
against the plain scipy loop of the same distributed model, in one process.

Run::

    python benchmarks/bench_distributed.py [--elements 40] [--t-end 100] [--repeat 5]
                                           [--scipy-t-end 10] [--no-scipy]

The 1 000-m Table-1 string with ``--elements`` pipe elements, the paper's bit law and the
friction law with true sticking, ω0 = 9 rad/s from rest (stick–slip) and from steady
rotation.  For each case it prints

* the kernel's CPU time of the ``--t-end`` run (thread time of
  ``SegmentSimulator.advance``, after compilation; best of ``--repeat``, the lumped and
  distributed runs interleaved so that the machine's drift hits both) with N elements and
  with the lumped string (N = 1, same bit law, same scenario), their ratio (issue 11:
  at most 15×), and the accepted steps and right-hand-side evaluations of both: the ratio
  is (steps N / steps 1) × (cost of a step N / cost of a step 1); and the mean step of
  the N-element run times the chain's highest mode, h ω_max (DOP853 is stable on the
  imaginary axis up to 5.96; ``benchmarks/chain_steps.py`` says what sets the step);
* the plain scipy loop of the same N-element model
  (``drillctl.validation.distributed_loop``: NumPy ``string_rhs``, ``solve_ivp`` DOP853,
  the bit's stick and slip as terminal events) over the first ``--scipy-t-end`` seconds
  only, its time scaled per simulated second to ``--t-end``, against the kernel's full
  run (issue 11: at least 200×), and against the kernel over the same short horizon.

Tolerances: the kernel's defaults (rtol 1e-8, atol rtol × each state's natural scale,
the angles φ, φ_d, ψ_i 1e-8 rad absolute); the scipy loop gets the same atol per state and
rtol 1e-8 on every state (``solve_ivp`` has one rtol, so its angles are looser by
1e-8 |φ|, and it takes fewer steps: see the evaluation counts).  Not a test: only the
ratios measured in one run mean anything.  The machine is printed first.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import numba
import numpy as np
import scipy

from drillctl import _hybrid
from drillctl.linear.distributed import torsional_chain_modes
from drillctl.parameters import DrillstringParameters
from drillctl.scenario import Scenario, SimulationOptions
from drillctl.simulate import SegmentSimulator
from drillctl.validation.distributed_loop import simulate_distributed


def machine() -> str:
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}; "
        f"Python {sys.version.split()[0]}, numpy {np.__version__}, numba {numba.__version__}, "
        f"scipy {scipy.__version__}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )


def kernel_run(params, scenario, options) -> tuple[float, dict[str, int]]:
    """(thread CPU seconds, counters) of one compiled run."""
    sim = SegmentSimulator(params, scenario, options)
    t0 = time.thread_time()
    sim.advance(scenario.t_end)
    dt = time.thread_time() - t0
    assert sim.t >= scenario.t_end, sim.status
    return dt, sim.workspace.counters


def best_pair(lumped, field, scenario, options, repeat):
    """Best times (s) and counters of the lumped and the field run, interleaved."""
    best = {"lumped": (np.inf, {}), "field": (np.inf, {})}
    for _ in range(repeat):
        for key, params in (("lumped", lumped), ("field", field)):
            dt, counters = kernel_run(params, scenario, options)
            if dt < best[key][0]:
                best[key] = (dt, counters)
    return best["lumped"], best["field"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=40, help="pipe elements N (default 40)")
    ap.add_argument("--t-end", type=float, default=100.0, help="run length (s)")
    ap.add_argument("--w0", type=float, default=9.0, help="table speed (rad/s)")
    ap.add_argument("--repeat", type=int, default=5, help="kernel runs of each (best taken)")
    ap.add_argument("--scipy-t-end", type=float, default=10.0, help="scipy horizon (s)")
    ap.add_argument("--no-scipy", action="store_true", help="time the kernel only")
    args = ap.parse_args()
    n, T = args.elements, args.t_end
    options = SimulationOptions()
    print(f"machine: {machine()}")
    print(
        f"{T:g}-s runs, w0 = {args.w0:g} rad/s, rtol {options.rtol:g}, output every "
        f"{options.output_dt:g} s; kernel CPU time, best of {args.repeat}\n"
    )
    for pipe in (False, True):
        for friction in (False, True):
            _hybrid.warm_up("advance", pipe=pipe, friction=friction)
    header = (
        f"{'case':<22} {'N=' + str(n):>9} {'lumped':>8} {'ratio':>7}   "
        f"{'steps N / 1':>15} {'RHS N / 1':>17} {'us/step N / 1':>14} {'h w_max':>8}"
    )
    print(header)
    print("-" * len(header))
    results = []
    for law in ("paper", "friction"):
        for initial in ("rest", "steady"):
            scen = Scenario(table_speed=args.w0, t_end=T, initial=initial)
            lumped = DrillstringParameters(bit_law=law)
            field = DrillstringParameters(pipe_elements=n, bit_law=law)
            (t1, c1), (tn, cn) = best_pair(lumped, field, scen, options, args.repeat)
            per_step = [
                t / (c["steps"] + c["rejected_steps"]) * 1e6 for t, c in ((tn, cn), (t1, c1))
            ]
            hw = T / cn["steps"] * float(torsional_chain_modes(field).frequencies[-1])
            steps = f"{cn['steps']:>7}/{c1['steps']:<7}"
            rhs = f"{cn['rhs_evaluations']:>8}/{c1['rhs_evaluations']:<8}"
            print(
                f"{law + ', ' + initial:<22} {tn * 1e3:7.1f}ms {t1 * 1e3:6.2f}ms {tn / t1:6.1f}x   "
                f"{steps} {rhs} {per_step[0]:6.2f}/{per_step[1]:<5.2f}  {hw:7.2f}"
            )
            results.append((law, initial, scen, field, tn, cn))
    print(f"\ntarget (issue 11): N = {n} at most 15x the lumped run")
    if args.no_scipy:
        return 0

    ts = args.scipy_t_end
    print(
        f"\nscipy loop (validation.distributed_loop) of the same N = {n} model over the first "
        f"{ts:g} s, scaled x{T / ts:g} to {T:g} s; the kernel over both horizons\n"
    )
    header = (
        f"{'case':<22} {'scipy ' + format(ts, 'g') + ' s':>10} {'-> ' + format(T, 'g') + ' s':>9} "
        f"{'kernel':>9} {'ratio':>7}   {'kernel ' + format(ts, 'g') + ' s':>11} {'ratio':>7}   "
        f"{'RHS scipy / kernel (' + format(ts, 'g') + ' s)':>26}"
    )
    print(header)
    print("-" * len(header))
    for law, initial, scen, field, tn, _ in results:
        short = Scenario(table_speed=scen.table_speed, t_end=ts, initial=initial)
        sim = SegmentSimulator(field, short, options)
        atol, _ = options.tolerances(sim.model)
        x0 = sim.workspace.state.copy()
        t_short, c_short = min(
            (kernel_run(field, short, options) for _ in range(args.repeat)), key=lambda r: r[0]
        )
        t0 = time.thread_time()
        ref = simulate_distributed(
            sim.model.string, x0, ts, rtol=options.rtol, atol=atol, output_step=options.output_dt
        )
        t_scipy = time.thread_time() - t0
        scaled = t_scipy * T / ts
        status = "" if ref.status == "success" else f"  (scipy: {ref.status})"
        print(
            f"{law + ', ' + initial:<22} {t_scipy:9.2f}s {scaled:8.1f}s {tn * 1e3:7.1f}ms "
            f"{scaled / tn:6.0f}x   {t_short * 1e3:9.2f}ms {t_scipy / t_short:6.0f}x   "
            f"{ref.rhs_evaluations:>12} / {c_short['rhs_evaluations']:<10}{status}"
        )
    print("\ntarget (issue 11): the kernel at least 200x the plain scipy loop")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
