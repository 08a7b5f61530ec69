"""``drillctl sweep``: run a study file, or a quick sweep described on the command line.

Examples::

    drillctl sweep studies/controller_map/w0_wr.toml
    drillctl sweep --axis w0=6:15:10 --axis wr=0.5:6:8 --wa 1 --controller pi \\
        --t-end 50 --out store.zarr [--scheduler tcp://127.0.0.1:8786] [--workers 2]
    drillctl sweep --preset field-3000m --pipe-elements 10 --axis w0=2:20:10 \\
        --axis plant.wob_mean=50e3:200e3:4 --t-end 120 --out wob_rpm.zarr

``--preset``, ``--pipe-elements`` and ``--bit-law`` go into the study's ``[plant]`` (a
study file's too: they override its table, and its store then holds another study, so
give ``--out``).

Interrupted sweeps (Ctrl-C, a kill, a lost machine) resume where they stopped when
the same command is run again.
"""

from __future__ import annotations

import argparse
import json
import sys

from ..sweep.study import MAX_CASES
from ._args import count, real
from ._plant_options import PLANT_OPTIONS, add_plant_options, plant_overrides
from .cmd_simulate import _initial

HELP = "run a parameter sweep (study file or --axis ...) into a resumable Zarr store"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "study", nargs="?", metavar="STUDY.toml", help="study file (see docs/studies.md)"
    )
    q = p.add_argument_group("quick sweep (without a study file)")
    q.add_argument(
        "--axis",
        action="append",
        default=[],
        metavar="NAME=SPEC",
        help="swept axis: w0, wa, wr (or table_speed, speed_amplitude, speed_frequency), "
        "plant.FIELD, drive.FIELD or controller.NAME.KEY; SPEC is start:stop:count or a "
        "comma list (repeatable)",
    )
    q.add_argument("--w0", type=real(), help="mean speed ω0 when not swept, rad/s (default 9)")
    q.add_argument(
        "--wa", type=real(), help="fluctuation amplitude ωa when not swept, rad/s (default 0)"
    )
    q.add_argument(
        "--wr", type=real(), help="fluctuation frequency ωr when not swept, rad/s (default 0)"
    )
    q.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="NAME",
        help="controller to compare: open-loop (prescribed table speed), pi, softspeed, ... "
        "(repeatable; default open-loop)",
    )
    q.add_argument("--t-end", type=real(), help="duration, s (default 100)")
    q.add_argument("--window", metavar="T0:T1", help="metric window, s (default the last half)")
    q.add_argument(
        "--ic",
        type=_initial,
        metavar="{rest,steady,STATE}",
        help="initial condition (default rest), or the 8 numbers of a state, as for simulate",
    )
    q.add_argument(
        "--config",
        metavar="FILE",
        help="TOML with [plant] [drive] [simulation] [controller.NAME] [measurement]",
    )
    q.add_argument("--name", default="quick", help="study name (default quick)")
    q.add_argument(
        "--ensemble",
        type=int,
        metavar="N",
        help="run each cell as N nearby starts and store the metrics' medians and quartiles "
        "and the fraction of runs with impacts, contact, stick-slip, backward rotation "
        "(a study file: an [ensemble] table)",
    )
    q.add_argument("--seed", type=int, help="seed of the ensemble's perturbations (default 0)")
    add_plant_options(p)
    r = p.add_argument_group("running")
    r.add_argument("--out", metavar="STORE.zarr", help="result store (default: the study's output)")
    r.add_argument(
        "--scheduler", metavar="ADDRESS", help="Dask scheduler address (tcp://host:port)"
    )
    r.add_argument("--workers", type=count(1), help="local worker processes (default: all cores)")
    r.add_argument(
        "--batch-size",
        type=count(1),
        help="cases per task (default: up to 16, shrinking to 1 at the end)",
    )
    r.add_argument(
        "--max-cases",
        type=count(1),
        metavar="N",
        help=f"largest grid (cells) to run; default {MAX_CASES:,}: a larger grid is refused "
        "unless this is raised",
    )
    r.add_argument(
        "--runner",
        metavar="MODULE:FUNCTION",
        help="case runner (default drillctl.sweep.runner:run_case, the simulator)",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar even on a terminal")
    r.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def _quick_study(args: argparse.Namespace):  # -> Study
    from ..config import load_config
    from ..errors import ConfigError
    from ..scenario import SCENARIO_ALIASES
    from ..sweep.study import OPEN_LOOP, Study, parse_axis

    axes = []
    for text in args.axis:
        name, sep, spec = text.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--axis {text!r}: expected NAME=start:stop:count or NAME=v1,v2,...")
        axes.append(parse_axis(name.strip(), spec))
    scenario: dict = {}
    for key in ("w0", "wa", "wr"):
        value = getattr(args, key)
        if value is not None:
            field = SCENARIO_ALIASES[key]
            swept = [a.name for a in axes if a.kind == "scenario" and a.key == field]
            if swept:
                raise ConfigError(f"--{key} and --axis {swept[0]}=... both given; keep one")
            scenario[key] = value
    if args.t_end is not None:
        scenario["t_end"] = args.t_end
    if args.window is not None:
        t0, sep, t1 = args.window.partition(":")
        try:
            scenario["metric_window"] = [float(t0), float(t1)]
        except ValueError:
            raise ConfigError(
                f"--window {args.window!r}: expected T0:T1 in s, e.g. 50:100"
            ) from None
    if args.ic is not None:
        scenario["initial"] = args.ic
    raw: dict = {}
    if args.config is not None:
        from ..config import read_toml

        # validates the tables and their keys; [observer] has no use in a sweep
        load_config(
            args.config,
            uses=("plant", "drive", "simulation", "controller", "measurement"),
            user="drillctl sweep",
        )
        raw = read_toml(args.config)
    return Study(
        name=args.name,
        controllers=tuple(args.controller) or (OPEN_LOOP,),
        axes=tuple(axes),
        scenario=scenario,
        plant=dict(raw.get("plant", {})),
        drive=dict(raw.get("drive", {})),
        simulation=dict(raw.get("simulation", {})),
        controller_tables={k: dict(v) for k, v in raw.get("controller", {}).items()},
        measurement=dict(raw.get("measurement", {})),
        ensemble=(
            {"size": args.ensemble, "seed": 0 if args.seed is None else args.seed}
            if args.ensemble is not None
            else {}
        ),
    )


def _with_plant_options(study, args: argparse.Namespace):  # (Study, Namespace) -> Study
    """``study`` with ``--preset``, ``--pipe-elements``, ``--bit-law`` in its ``[plant]``
    (validated again, axis by axis, by the Study)."""
    import dataclasses

    from ..errors import ConfigError

    overrides = plant_overrides(args)
    if not overrides:
        return study
    for a in study.axes:
        if a.kind == "plant" and a.key in overrides:
            raise ConfigError(f"{PLANT_OPTIONS[a.key]} and the axis {a.name} both given; keep one")
    return dataclasses.replace(study, plant={**study.plant, **overrides})


def run(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..sweep.engine import DEFAULT_RUNNER, run_sweep
    from ..sweep.study import load_study

    quick = (
        args.axis
        or args.controller
        or any(
            getattr(args, k) is not None
            for k in ("w0", "wa", "wr", "t_end", "window", "ic", "config", "ensemble", "seed")
        )
    )
    if args.study:
        if quick:
            raise ConfigError(
                "a study file and quick-sweep options (--axis, --w0, --controller...) both given; "
                "put the axes in the study file or drop it"
            )
        study = load_study(args.study)
    else:
        study = _quick_study(args)
    study = _with_plant_options(study, args)
    out = args.out or study.output
    if out is None:
        if not args.study:
            raise ConfigError("--out STORE.zarr is needed for a quick sweep")
        out = f"{study.name}.zarr"
    # SIGTERM (kill, a batch system's time limit) ends the sweep like Ctrl-C: the pool
    # is shut down and the store consolidated; the journal already holds every result.
    import signal

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        summary = run_sweep(
            study,
            out,
            runner=DEFAULT_RUNNER if args.runner is None else args.runner,
            workers=args.workers,
            scheduler=args.scheduler,
            batch_size=args.batch_size,
            progress=False if args.no_progress else None,
            max_cases=MAX_CASES if args.max_cases is None else args.max_cases,
        )
    except KeyboardInterrupt:
        from ..sweep.store import Journal, journal_path

        # Only what is true now: the journal holds every finished case; the store is a
        # view of it, rebuilt by the next run (or by drillctl report) if it lags behind.
        journal = Journal(journal_path(out))
        done = len(journal) if journal.exists() else 0
        if done:
            where = f"kept in {journal_path(out)}"
            print(
                f"drillctl sweep: stopped; {done} finished case(s) are {where} (the store "
                f"{out} is rebuilt from it when it lags behind). Run the same command again "
                "to run only the missing cases.",
                file=sys.stderr,
            )
        else:
            print(
                "drillctl sweep: stopped before any case finished; nothing to keep. Run the "
                "same command again to start.",
                file=sys.stderr,
            )
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    if args.json:
        print(json.dumps(summary.to_dict(), indent=2))
    else:
        print(
            f"{summary.out}: {summary.n_cases} cases ({summary.n_cells} grid cells); "
            f"{summary.n_skipped} already done, {summary.n_run} run now "
            f"({summary.n_ok} ok, {summary.n_failed} failed) in {summary.wall_time:.1f} s "
            f"on {summary.workers} {summary.backend} worker(s)"
        )
        if summary.n_stale:
            print(
                f"{summary.n_stale} case(s) recorded under older metric definitions were run "
                "again (drillctl.metrics.METRICS_VERSION)",
                file=sys.stderr,
            )
        if summary.first_failure:
            print(f"first failure: {summary.first_failure}", file=sys.stderr)
    # failed cases (the runner raised) are in the store with their messages and the first
    # is printed; when every case run now failed, the exit status says so too
    return 1 if summary.n_failed and not summary.n_ok else 0
