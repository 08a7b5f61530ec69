"""Closed loop against open loop: right-hand sides per sample and the cost of a 100-s run.

Run as a script (nothing is asserted)::

    python benchmarks/bench_closed_loop.py [--t-end 100] [--repeat 7] [--ensemble 8]

Each case is ω0 = 9 rad/s from rest, default drive, 10-ms sampling (the compiled loop of
each linear law, ``drillctl._hybrid.run_linear_law``, and the MPC's compiled
QP law, ``run_mpc_law``), and the open-loop run of the same
scenario (prescribed table) as the baseline, all in this process.  Printed per case:
right-hand-side evaluations per sample, accepted steps per sample, events, and the
best of ``--repeat`` runs (cases interleaved) of the whole ``drillctl.simulate`` call
(the controller built beforehand) and of its compiled integration, as times and as
ratios to the open-loop run.

A sample costs one DOP853 step (12 stages) and the derivative at the new torque (one
evaluation), 13 in all, when the wall is out of reach; a step near the wall adds the
three dense-output stages its event search needs, and every event (an impact, a
contact switch) one more step.  ``--ensemble N`` runs the PI case from N starts moved by
1e-3 b_c × N(0, 1) in x and y (seed 0), to show how typical its event count is.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from drillctl.controllers import make_controller
from drillctl.dynamics import plant_model
from drillctl.parameters import DrillstringParameters, DriveParameters
from drillctl.scenario import Scenario, initial_state
from drillctl.simulate import simulate

CONTROLLERS = ("pi", "stiff-pi", "softspeed", "torque-feedback", "lqr", "mpc")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=100.0)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--ensemble", type=int, default=0, help="PI from N nearby starts")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args()
    params, drive = DrillstringParameters(), DriveParameters()
    scenario = Scenario(table_speed=9.0, t_end=args.t_end, initial="rest")
    n_samples = round(args.t_end / 0.01)

    def run(name: str, ctl: object):  # type: ignore[no-untyped-def]
        if ctl is None:
            return simulate(params, scenario)
        return simulate(params, scenario, drive=drive, controller=ctl)

    def build(name: str) -> object:  # the design (python-control for LQR) is not timed
        return None if name == "open loop" else make_controller(name, params, drive)

    names = ("open loop", *CONTROLLERS)
    for name in names:
        run(name, build(name))  # load the kernels
    best: dict[str, dict[str, float]] = {
        n: {"whole_s": np.inf, "integration_s": np.inf} for n in names
    }
    counters: dict[str, dict[str, int]] = {}
    for _ in range(args.repeat):
        for name in names:
            ctl = build(name)
            t0 = time.perf_counter()
            res = run(name, ctl)
            whole = time.perf_counter() - t0
            b = best[name]
            b["whole_s"] = min(b["whole_s"], whole)
            b["integration_s"] = min(b["integration_s"], res.integration_seconds)
            counters[name] = dict(res.counters)
    base = best["open loop"]
    out: dict[str, object] = {
        "cores": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "t_end_s": args.t_end,
        "samples": n_samples,
    }
    print(
        f"{'case':16s} {'rhs/sample':>10s} {'steps/sample':>12s} {'events':>7s} "
        f"{'whole ms':>9s} {'x open':>7s} {'kernel ms':>9s} {'x open':>7s}"
    )
    for name in names:
        c, b = counters[name], best[name]
        row = {
            **c,
            **b,
            "rhs_per_sample": c["rhs_evaluations"] / n_samples,
            "steps_per_sample": c["steps"] / n_samples,
            "whole_over_open_loop": b["whole_s"] / base["whole_s"],
            "integration_over_open_loop": b["integration_s"] / base["integration_s"],
        }
        out[name] = row
        print(
            f"{name:16s} {row['rhs_per_sample']:10.2f} {row['steps_per_sample']:12.2f} "
            f"{c['events_total']:7d} {b['whole_s'] * 1e3:9.2f} {row['whole_over_open_loop']:7.2f} "
            f"{b['integration_s'] * 1e3:9.2f} {row['integration_over_open_loop']:7.2f}"
        )
    if args.ensemble:
        model = plant_model(params, table_speed=9.0, drive=drive)
        x0 = np.asarray(initial_state(model, "rest"), dtype=float)
        rng = np.random.default_rng(0)
        b_c = params.lumped().b_c
        rows = []
        for i in range(args.ensemble):
            x = x0.copy()
            if i:
                x[:2] += 1e-3 * b_c * rng.standard_normal(2)
            start = Scenario(table_speed=9.0, t_end=args.t_end, initial=tuple(x))
            res = simulate(params, start, drive=drive,
                           controller=make_controller("pi", params, drive))  # fmt: skip
            rows.append((res.counters["rhs_evaluations"] / n_samples, res.counters["events_total"]))
        per_sample, events = np.array(rows).T
        out["pi_ensemble"] = {"rhs_per_sample": per_sample.tolist(), "events": events.tolist()}
        print(
            f"PI from {args.ensemble} nearby starts: rhs/sample median {np.median(per_sample):.1f} "
            f"(range {per_sample.min():.1f}-{per_sample.max():.1f}), events median "
            f"{np.median(events):.0f} (range {events.min():.0f}-{events.max():.0f})"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
