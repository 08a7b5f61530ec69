"""Sweep throughput: cases per second for 100-s closed-loop PI runs, 1 → 2 workers.

Run as a script (nothing is asserted; the machine's load changes absolute numbers,
the ratios less so)::

    python benchmarks/bench_sweep.py [--cases 40] [--t-end 100] [--plant field] [--repeat 3]
                                     [--json out.json]

Measured in the same run:

* **serial baseline** — the shipped runner called in a plain loop in this process
  (no engine, no journal, no processes): the cost of the simulations alone;
* **engine, 1 worker** and **engine, 2 workers** — ``run_sweep`` on the local process
  pool into a fresh store, journal writes and consolidation included (xarray and zarr
  are imported before any timed run: a one-off ~1.5 s that a first sweep pays);
* **bare, 2 processes** — the same cases split over two forked processes (every other
  case to each) with no engine at all: what two processes give on this machine, the
  ceiling of the engine's scaling (on a VM whose two vCPUs do not both get a whole core
  the shortfall shows as *steal* time, reported per run from ``/proc/stat``);
* ratios: engine(1) / serial (engine overhead), engine(2) / engine(1) (scaling),
  serial / bare(2) (the machine's ceiling) and bare(2) / engine(2) (the engine's share);
* the same overhead in CPU time (this process and its finished workers, ``getrusage``),
  which other jobs on a shared machine do not inflate as they do wall time (scaling, a
  wall-time figure, needs a quiet machine);
* the projection of a 10 000-case map at the 2-worker rate (target: < 5 min);
* the engine alone: the same sweep with a no-op runner (process pool, journal,
  consolidation — the fixed and per-case cost that is not simulation);
* memory: peak Python heap (tracemalloc) of the coordinating process during a
  4 000-case and a 1 000-case sweep of a no-op runner; the difference per extra case
  is what grows with the sweep: the result arrays with their text labels and the
  case-id index of consolidation (about 1.4 KiB a case here; no time series).

The cases are a ω0 × ωr grid (ω0 from 6 to 15 rad/s, ωr from 0.5 to 6 rad/s, ωa =
1 rad/s) under the PI controller, from rest, so impacts, contact and stick–slip
all occur: a representative, not a friendly, mix.  ``--plant field`` runs the same grid
on a field-scale plant, the paper's string with a 10-element distributed pipe and the
friction bit law (``pipe_elements = 10``, ``bit_law = "friction"``; issue 11: sweeps of
field-string cases must scale as the lumped ones do).

``--repeat N`` runs the serial loop and the two engine runs N times, in alternating order
(serial, 1, 2 workers; then 2, 1, serial; ...), and reports each ratio per repetition
(both of its runs from the same repetition, so a load that comes and goes moves both)
and their median; the top-level figures are then medians over the repetitions.  On a
shared machine quote the load averages (``load_average_1min`` per repetition) with them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

from drillctl.sweep import Study, run_sweep, unique_cases
from drillctl.sweep import runner as shipped  # not "import warmup": see null_run


def null_run(spec):
    """A runner that costs nothing: isolates the engine's own time and memory.

    (This module must not define ``warmup``, or the engine would load the simulator
    for it.)
    """
    return {"metrics": {"ssi": spec["scenario"]["w0"]}}


PLANTS = {"paper": {}, "field": {"pipe_elements": 10, "bit_law": "friction"}}
"""The ``--plant`` choices: the study's ``[plant]`` table."""


def _study(n: int, t_end: float, plant: str = "paper") -> Study:
    n_w0 = max(2, round(math.sqrt(n)))
    n_wr = max(1, math.ceil(n / n_w0))
    return Study.from_mapping(
        {
            "study": {"name": "bench", "controllers": ["pi"]},
            "scenario": {"t_end": t_end, "wa": 1.0, "initial": "rest"},
            "plant": dict(PLANTS[plant]),
            "axes": {
                "w0": {"start": 6.0, "stop": 15.0, "count": n_w0},
                "wr": {"start": 0.5, "stop": 6.0, "count": n_wr},
            },
        }
    )


def _peak_heap(n: int) -> float:
    """Peak Python heap (MiB, tracemalloc) of the coordinating process during an n-case
    sweep of the no-op runner, after a small sweep has done the imports."""
    study = Study.from_mapping({"axes": {"w0": {"start": 1.0, "stop": 2.0, "count": n}}})
    with tempfile.TemporaryDirectory() as d:
        run_sweep(study, Path(d) / "warm.zarr", runner="bench_sweep:null_run", workers=2,
                  progress=False)  # fmt: skip
        tracemalloc.start()
        try:
            run_sweep(study, Path(d) / "s.zarr", runner="bench_sweep:null_run", workers=2,
                      progress=False)  # fmt: skip
            return tracemalloc.get_traced_memory()[1] / 2**20
        finally:
            tracemalloc.stop()


def _null_sweep_seconds(study: Study) -> float:
    with tempfile.TemporaryDirectory() as d:
        return run_sweep(study, Path(d) / "n.zarr", runner="bench_sweep:null_run", workers=2,
                         progress=False).wall_time  # fmt: skip


def _cpu() -> float:
    """CPU seconds of this process and of its children that have exited."""
    me, kids = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _steal() -> float:
    """CPU seconds the hypervisor has taken from this machine's CPUs since boot (the
    ``steal`` column of ``/proc/stat``; 0 where there is none)."""
    try:
        fields = Path("/proc/stat").read_text().split("\n", 1)[0].split()
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


def _run_share(cases: list, k: int, n: int) -> None:
    for _, spec in cases[k::n]:
        shipped.run_case(spec)


def _bare_processes(cases: list, n: int) -> float:
    """Wall time (s) of the cases split over ``n`` forked processes (every n-th case to
    each), with no engine: no journal, no results sent back, no consolidation."""
    import multiprocessing

    ctx = multiprocessing.get_context("fork")
    t0 = time.perf_counter()
    procs = [ctx.Process(target=_run_share, args=(cases, k, n)) for k in range(n)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    return time.perf_counter() - t0


def _one_repetition(study: Study, cases: list, order: tuple[str, ...]) -> dict[str, float]:
    """The serial loop, two bare processes and the engine on 1 and 2 workers, in
    ``order``; times and ratios."""
    out: dict[str, float] = {"load_average_1min": os.getloadavg()[0]}
    for what in order:
        st0 = _steal()
        if what == "serial":
            t0, c0 = time.perf_counter(), _cpu()
            statuses = [shipped.run_case(spec)["status"] for _, spec in cases]
            out["serial_s"] = time.perf_counter() - t0
            out["serial_cpu_s"] = _cpu() - c0
            out["failed"] = sum(s != "ok" for s in statuses)
            out["serial_steal_s"] = _steal() - st0
            continue
        if what == "bare2":
            out["bare_2proc_s"] = _bare_processes(cases, 2)
            out["bare_2proc_steal_s"] = _steal() - st0
            continue
        workers = int(what)
        with tempfile.TemporaryDirectory() as d:
            c0 = _cpu()
            s = run_sweep(study, Path(d) / "b.zarr", workers=workers, progress=False)
            out[f"engine_{workers}w_cpu_s"] = _cpu() - c0  # the workers have exited
            out[f"engine_{workers}w_steal_s"] = _steal() - st0
        out[f"engine_{workers}w_s"] = s.wall_time
        out[f"engine_{workers}w_cases_per_s"] = s.n_run / s.wall_time
    out["serial_cases_per_s"] = len(cases) / out["serial_s"]
    out["engine_overhead_ratio_1w_vs_serial"] = out["engine_1w_s"] / out["serial_s"]
    out["engine_overhead_cpu_ratio_1w_vs_serial"] = out["engine_1w_cpu_s"] / out["serial_cpu_s"]
    out["engine_overhead_cpu_ratio_2w_vs_serial"] = out["engine_2w_cpu_s"] / out["serial_cpu_s"]
    out["scaling_2w_vs_1w"] = out["engine_2w_cases_per_s"] / out["engine_1w_cases_per_s"]
    # what two processes give on this machine without any engine (a VM whose two vCPUs
    # do not both get a whole core shows it as steal), and the engine's share of that
    out["bare_scaling_2proc_vs_serial"] = out["serial_s"] / out["bare_2proc_s"]
    out["engine_2w_vs_bare_2proc"] = out["bare_2proc_s"] / out["engine_2w_s"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--plant", choices=sorted(PLANTS), default="paper",
                    help="paper: lumped string; field: 10 pipe elements, friction bit")  # fmt: skip
    ap.add_argument("--repeat", type=int, default=1, help="repetitions (alternating order)")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--no-memory", action="store_true", help="skip the memory measurement")
    args = ap.parse_args()

    study = _study(args.cases, args.t_end, args.plant)
    cases = list(unique_cases(study))
    shipped.warmup([cases[0][1]])  # the kernels of this plant, loaded before any timing
    _null_sweep_seconds(study)  # imports xarray/zarr once, so no timed run pays for it
    orders = (("serial", "1", "2", "bare2"), ("bare2", "2", "1", "serial"))
    runs = [_one_repetition(study, cases, orders[k % 2]) for k in range(max(1, args.repeat))]
    out: dict[str, object] = {
        "cases": len(cases),
        "t_end_s": args.t_end,
        "controller": "pi",
        "plant": args.plant,
        "cores": os.cpu_count(),
        "repeat": len(runs),
    }
    for key in runs[0]:
        values = [r[key] for r in runs]
        out[key] = max(values) if key == "failed" else statistics.median(values)
        if len(runs) > 1:
            out[f"{key}_runs"] = values
    out["projected_10000_cases_2w_s"] = 10_000 / float(out["engine_2w_cases_per_s"])  # type: ignore[arg-type]
    out["target_10000_cases_s"] = 300.0
    out["engine_only_s_same_cases_noop_runner"] = _null_sweep_seconds(study)
    if not args.no_memory:
        small, large = _peak_heap(1000), _peak_heap(4000)
        out["peak_heap_1000_cases_MiB"] = small
        out["peak_heap_4000_cases_MiB"] = large
        out["heap_per_extra_case_KiB"] = (large - small) * 1024 / 3000
    out["peak_rss_this_process_MiB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        Path(args.json).write_text(text + "\n")


if __name__ == "__main__":
    main()
