"""Reference runs beside the robustness grid: a digest of every path through the loop.

Run::

    python benchmarks/reference_runs.py --digest before.json     # on the old code
    python benchmarks/reference_runs.py --compare before.json    # on the new code

The robustness grid (``benchmarks/robustness_grid.py``) covers the open-loop kernel;
these runs cover what it does not: each controller (compiled linear laws, the compiled
MPC and the Python-stepped casadi/daqp MPC), an observer in the loop, measurement noise,
bias, quantization and delay, a fluctuating reference, runs that end early (guards),
``SegmentSimulator`` with torques set from Python, and an estimate of a recorded file.
Each run's digest is a SHA-1 of its time, states, contact states, motor torque, event
log, counters and controller log; ``--compare`` prints which runs differ and, for those,
the largest relative state difference (the way to show agreement to tolerance when the
arithmetic order had to change).  Not a test: nothing here is timed.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

import drillctl
from drillctl.parameters import DrillstringParameters, DriveParameters

_HERE = Path(__file__).resolve().parent


def _api() -> Any:
    """The simulation API, wherever this version of drillctl keeps it."""
    for name in ("drillctl.simulation", "drillctl.simulate"):
        try:
            mod = __import__(name, fromlist=["simulate"])
        except ImportError:
            continue
        if hasattr(mod, "SegmentSimulator"):
            return mod
    raise SystemExit("cannot find drillctl's simulation API")


def _scenario_api() -> Any:
    for name in ("drillctl.scenario", "drillctl.simulate"):
        try:
            mod = __import__(name, fromlist=["Scenario"])
        except ImportError:
            continue
        if hasattr(mod, "Scenario"):
            return mod
    raise SystemExit("cannot find drillctl's Scenario")


def _digest_result(res: Any) -> tuple[str, dict[str, np.ndarray]]:
    h = hashlib.sha1()
    arrays: dict[str, np.ndarray] = {
        "time": np.asarray(res.time),
        "states": np.asarray(res.states),
        "contact_state": np.asarray(res.contact_state),
    }
    if res.motor_torque is not None:
        arrays["motor_torque"] = np.asarray(res.motor_torque)
    for key in sorted(res.controller_log):
        arrays[f"log_{key}"] = np.asarray(res.controller_log[key])
    for key, arr in arrays.items():
        h.update(key.encode())
        h.update(np.ascontiguousarray(arr).tobytes())
    # the event log by field name, so that fields added later do not change the digest
    for name in ("time", "kind", "mode", "e", "P_r", "P_theta", "vx_before", "vy_before",
                 "phidot_before", "vx_after", "vy_after", "phidot_after", "r_minus_bc",
                 "theta", "event_function"):  # fmt: skip
        h.update(name.encode())
        h.update(np.ascontiguousarray(res.events[name]).tobytes())
    counters = {k: res.counters[k] for k in sorted(res.counters)}
    h.update(json.dumps(counters).encode())
    h.update(res.status.name.encode())
    # kept beside the digest (not in it, which stays as it was), so that --compare can say
    # which parts of a run changed
    kept = dict(arrays)
    for name in res.events.dtype.names:
        kept[f"event_{name}"] = np.asarray(res.events[name])
    for k, v in counters.items():
        kept[f"counter_{k}"] = np.asarray(v)
    return h.hexdigest(), kept


def runs() -> dict[str, Any]:
    """name -> callable returning a SimulationResult (or arrays) of one reference run."""
    sim = _api()
    sa = _scenario_api()
    Scenario, SimulationOptions = sa.Scenario, sa.SimulationOptions
    from drillctl.controllers import make_controller
    from drillctl.measurement import MeasurementModel

    P = DrillstringParameters
    out: dict[str, Any] = {}

    def open_loop(name: str, params: Any, **kw: Any) -> None:
        opts = kw.pop("options", None)
        out[name] = lambda: sim.simulate(params, Scenario(**kw), opts)

    open_loop("ol_w9_rest", P(), table_speed=9.0, t_end=100.0, initial="rest")
    open_loop("ol_w9_rest_collars", P(inertia_convention="collars"), table_speed=9.0,
              t_end=100.0, initial="rest")  # fmt: skip
    open_loop("ol_w6.5_steady", P(), table_speed=6.5, t_end=100.0, initial="steady")
    open_loop("ol_w7_wr2_steady", P(), table_speed=7.0, speed_amplitude=1.0,
              speed_frequency=2.0, t_end=100.0, initial="steady")  # fmt: skip
    open_loop("ol_rolling_start", P(), table_speed=9.0, t_end=30.0,
              initial=(0.0999999, 0.0, 0.0, 0.0, 0.0, 9.0, 0.0, 9.0))  # fmt: skip
    open_loop("ol_soft_wall", P(yield_strength=1e8), table_speed=6.5, t_end=60.0,
              initial="steady")  # fmt: skip
    open_loop("ol_no_torsion", P(), table_speed=8.0, t_end=50.0, initial="rest", torsion=False)
    open_loop("ol_max_events", P(), table_speed=6.5, t_end=100.0, initial="steady",
              options=SimulationOptions(max_events=50))  # fmt: skip
    open_loop("ol_rtol1e-10", P(), table_speed=8.0, t_end=60.0, initial="rest",
              options=SimulationOptions(rtol=1e-10))  # fmt: skip
    open_loop("ol_output_dt", P(), table_speed=12.0, speed_amplitude=2.0, speed_frequency=4.0,
              t_end=40.0, initial="steady", options=SimulationOptions(output_dt=0.003))  # fmt: skip

    drive = DriveParameters()
    noisy = MeasurementModel(torque_noise_std=50.0, speed_noise_std=0.01, torque_bias=20.0,
                             torque_quantization=1.0, delay_samples=2, seed=7)  # fmt: skip
    for name in ("pi", "stiff-pi", "softspeed", "torque-feedback", "lqr"):

        def closed(name: str = name, meas: Any = None) -> Any:
            c = make_controller(name, P(), drive)
            return sim.simulate(P(), Scenario(table_speed=9.0, t_end=60.0), drive=drive,
                                controller=c, measurement=meas)  # fmt: skip

        out[f"cl_{name}"] = closed
        out[f"cl_{name}_noisy"] = lambda name=name: closed(name, noisy)

    def fluctuating() -> Any:
        c = make_controller("torque-feedback", P(), drive)
        return sim.simulate(P(), Scenario(table_speed=7.0, speed_amplitude=1.0,
                            speed_frequency=2.0, t_end=60.0, initial="steady"),
                            drive=drive, controller=c)  # fmt: skip

    out["cl_tf_fluctuating"] = fluctuating

    def mpc(table: Any = None) -> Any:
        c = make_controller("mpc", P(), drive, table)
        return sim.simulate(P(), Scenario(table_speed=9.0, t_end=20.0), drive=drive, controller=c)

    out["cl_mpc"] = mpc
    # the casadi/daqp MPC in the Python sample loop (cl_mpc until the compiled QP became
    # the default: its digest is that run's)
    out["cl_mpc_daqp"] = lambda: mpc({"mpc": {"solver": "daqp"}})

    def observer_loop() -> Any:
        from drillctl.observers import make_observer

        c = make_controller("lqr", P(), drive)
        obs = make_observer("ekf", P(), drive)
        return sim.simulate(P(), Scenario(table_speed=9.0, t_end=30.0), drive=drive,
                            controller=c, observer=obs, measurement=noisy,
                            state_source="observer")  # fmt: skip

    out["cl_lqr_ekf_observer"] = observer_loop

    def segments() -> Any:
        s = sim.SegmentSimulator(P(), Scenario(table_speed=9.0, t_end=10.0), drive=drive)
        t, k = 0.0, 0
        while s.t < 10.0 and k < 400:
            k += 1
            t = min(10.0, round(t + 0.025, 10))
            s.advance(t, torque=6000.0 + 3000.0 * np.sin(k / 7.0))
        return s.result()

    out["segment_simulator"] = segments

    def estimate() -> Any:
        from drillctl.observers import estimate_bit_speed, read_surface_csv

        rec = read_surface_csv(_HERE.parent / "examples" / "estimate_example.csv")
        est = estimate_bit_speed(rec, P().lumped())
        import dataclasses

        fields = (getattr(est, f.name) for f in dataclasses.fields(est))
        names = (f.name for f in dataclasses.fields(est))
        return {k: v for k, v in zip(names, fields, strict=True) if isinstance(v, np.ndarray)}

    out["estimate_example_csv"] = estimate
    return out


def _changed_parts(name: str, old: Any, new: dict[str, np.ndarray]) -> str:
    """Which kept parts of run ``name`` differ (counters with their values)."""
    prefix = f"{name}/"
    keys = sorted({k[len(prefix) :] for k in old.files if k.startswith(prefix)} | {
        k[len(prefix) :] for k in new if k.startswith(prefix)
    })  # fmt: skip
    same, differ = [], []
    for k in keys:
        a = old[prefix + k] if prefix + k in old.files else None
        b = new.get(prefix + k)
        if a is None or b is None:
            continue  # kept by one version only
        if a.shape == b.shape and a.tobytes() == b.tobytes():
            same.append(k)
        elif k.startswith("counter_"):
            differ.append(f"{k[8:]} {a.item()} -> {b.item()}")
        else:
            differ.append(k)
    return f"; {len(same)} parts the same, differ: {', '.join(differ) or '-'}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--digest", type=Path, help="write the digests (and the states) here")
    ap.add_argument("--compare", type=Path, help="compare with digests written by --digest")
    ap.add_argument("--only", help="run only the runs whose names contain this text")
    args = ap.parse_args()
    digests: dict[str, str] = {}
    keep: dict[str, np.ndarray] = {}
    for name, fn in runs().items():
        if args.only and args.only not in name:
            continue
        res = fn()
        if isinstance(res, dict):
            h = hashlib.sha1()
            for k in sorted(res):
                h.update(k.encode())
                h.update(np.ascontiguousarray(res[k]).tobytes())
            digests[name], arrays = h.hexdigest(), res
            status = "-"
        else:
            digests[name], arrays = _digest_result(res)
            status = f"{res.status.name}, {res.counters.get('events_total', 0)} events"
        for k, v in arrays.items():
            keep[f"{name}/{k}"] = v
        print(f"{name:28s} {digests[name][:12]}  {status}", flush=True)
    print(f"drillctl {drillctl.__version__}, {len(digests)} runs")
    if args.digest:
        args.digest.write_text(json.dumps(digests, indent=1))
        np.savez_compressed(args.digest.with_suffix(".npz"), **keep)
    if args.compare:
        old = json.loads(args.compare.read_text())
        npz = args.compare.with_suffix(".npz")
        old_arrays = np.load(npz) if npz.exists() else None
        differ = [n for n in digests if old.get(n) != digests[n]]
        print(f"bit-identical to {args.compare}: {len(digests) - len(differ)} of {len(digests)}")
        for n in differ:
            msg = "missing in the earlier file" if n not in old else "differs"
            if old_arrays is not None and f"{n}/states" in old_arrays.files:
                a, b = old_arrays[f"{n}/states"], keep.get(f"{n}/states")
                if b is not None and a.shape == b.shape:
                    scale = np.maximum(np.abs(a).max(axis=1, keepdims=True), 1e-300)
                    msg += f"; largest state difference {np.max(np.abs(a - b) / scale):.3g} "
                    msg += "(relative to each state's range)"
                elif b is not None:
                    msg += f"; shapes {a.shape} vs {b.shape}"
            if old_arrays is not None:
                msg += _changed_parts(n, old_arrays, keep)
            print(f"  {n}: {msg}")
        return 0 if not differ else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
