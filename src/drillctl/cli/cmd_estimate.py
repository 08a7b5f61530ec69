"""``drillctl estimate``: bit speed from recorded surface torque and drive speed."""

from __future__ import annotations

import argparse

from ._args import real
from ._recording import add_record_arguments

HELP = (
    "estimate the bit speed from a CSV of surface torque and drive speed (self-calibrating "
    "smoother or causal filter)"
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_record_arguments(p)
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="output CSV: time, bit_speed, bit_speed_std, stick_probability, flag "
        "(s, rad/s, rad/s, 1, bitmask) with FILE.json beside it",
    )
    p.add_argument(
        "--method",
        choices=("smoother", "filter", "wave"),
        default="smoother",
        help="smoother: offline, uses the whole record (default); filter: causal, what a "
        "running controller has; wave: from the pipe's torsional waves (d'Alembert: the "
        "[plant] pipe's section and length, no calibration, no bit law), for long strings "
        "whose pipe modes a one-spring model reads as bit motion",
    )
    p.add_argument(
        "--lowpass",
        type=float,
        metavar="RAD_S",
        help="--method wave: zero-phase low-pass of the estimate (rad/s), e.g. 20 on a "
        "record of drillctl's N-element pipe, whose waves disperse above its resolved band",
    )
    p.add_argument(
        "--calibrate",
        choices=("auto", "on", "off"),
        default="auto",
        help="identify k_T, J, noise and bit law from the record first: auto (default) unless "
        "the config has a [calibration] table; off: the configured string as is",
    )
    p.add_argument(
        "--observer",
        choices=("ekf", "ukf"),
        default="ekf",
        help="forward filter: ekf (default; exact Kalman filter for the random_walk law); ukf "
        "only with --method filter and no delay",
    )
    p.add_argument(
        "--episodes",
        metavar="FILE",
        default=None,
        help="stick-episode table start, end, duration (s) (default: OUT with .episodes.csv)",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        default=None,
        help="plot of the record, the estimate with its ±2σ band and the stick episodes "
        "(.png, .pdf, .svg)",
    )
    p.add_argument(
        "--max-gap",
        type=real(0.0, low_open=True),
        default=None,
        metavar="SECONDS",
        help="an interval longer than this restarts the filter, flagged (default: 10 x the "
        "median interval); shorter ones are predicted through",
    )
    p.add_argument(
        "--gate",
        type=float,
        default=6.0,
        metavar="SIGMAS",
        help="reject (and flag) a sample whose innovation exceeds this many standard "
        "deviations, at most 3 in a row (default: 6; 0: no gate)",
    )


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import math
    import sys
    from pathlib import Path

    from ..config import load_config
    from ..errors import ConfigError
    from ..observers import ObserverOptions
    from ..observers.calibration import Calibration
    from ..observers.pipeline import episodes_path, estimate_record, write_record_estimate
    from ._recording import (
        out_file,
        read_record,
        refuse_observer_sample_time,
        refuse_unused_drive,
        stage_printer,
    )

    # every output before any work: never over the recording or the config, nor each other
    inputs = (args.data, args.config)
    out_path = out_file(args.out, "--out", suffixes=(".csv",), what="a CSV file", inputs=inputs)
    taken: dict[str, str | Path | None] = {
        "--out": out_path,
        "the estimate's sidecar": f"{out_path}.json",
    }
    out_file(f"{out_path}.json", "--out", inputs=inputs)
    episodes = args.episodes if args.episodes is not None else str(episodes_path(out_path))
    out_file(episodes, "--episodes", suffixes=(".csv",), what="a CSV file", inputs=inputs,
             outputs=taken)  # fmt: skip
    taken["--episodes"] = episodes
    if args.plot is not None:
        from .cmd_simulate import _figure_suffixes

        out_file(args.plot, "--plot", suffixes=_figure_suffixes(), what="a figure file",
                 inputs=inputs, outputs=taken)  # fmt: skip
    if args.max_gap is not None and not (math.isfinite(args.max_gap) and args.max_gap > 0):
        raise ConfigError(f"--max-gap = {args.max_gap!r}: expected a duration > 0 s")
    if args.delay is not None and not (math.isfinite(args.delay) and args.delay >= 0):
        raise ConfigError(f"--delay = {args.delay!r}: expected a delay >= 0 s")
    if not (math.isfinite(args.gate) and args.gate >= 0):
        raise ConfigError(f"--gate = {args.gate!r}: expected a number of standard deviations >= 0")
    if args.observer == "ukf" and args.method != "filter":
        raise ConfigError("--observer ukf runs only as the causal filter: add --method filter")
    if args.lowpass is not None and args.method != "wave":
        raise ConfigError(f"--lowpass = {args.lowpass!r}: only with --method wave")
    if args.method == "wave":
        if args.calibrate == "on":
            raise ConfigError("--calibrate on: --method wave calibrates nothing (the pipe's "
                              "section and length are the model)")  # fmt: skip
        if args.lowpass is not None and not (math.isfinite(args.lowpass) and args.lowpass > 0):
            raise ConfigError(f"--lowpass = {args.lowpass!r}: expected a corner > 0 rad/s")
    cfg = load_config(
        args.config, uses=("plant", "observer", "calibration", "drive"), user="drillctl estimate"
    )
    refuse_observer_sample_time(cfg.observer, "estimate")
    if args.method != "wave" and cfg.plant.pipe_elements > 1:
        import warnings

        warnings.warn(
            f"the [plant] pipe is distributed ({cfg.plant.pipe_elements} elements over "
            f"{cfg.plant.pipe_length:g} m) but --method {args.method} fits one torsional "
            "mode, which reads the pipe's waves as bit motion (19-28 % of the table speed on "
            "the 3-km field string in stick-slip, against 1.6-2.8 % for --method wave: "
            "studies/distributed_pipe); consider --method wave",
            UserWarning,
            stacklevel=1,
        )
    options = ObserverOptions.from_mapping(dict(cfg.observer))
    bit_law = args.bit_law or (options.bit_torque if "bit_torque" in cfg.observer else "auto")
    calibration = Calibration.from_mapping(cfg.calibration) if cfg.calibration else None
    calibrate = args.calibrate == "on" or (args.calibrate == "auto" and calibration is None)
    if args.calibrate == "on":
        calibration = None
    if args.calibrate == "off" and calibration is not None and args.config is not None:
        pass  # the [calibration] values are used as they are
    if args.delay is None and "measurement_delay" in cfg.observer:
        args.delay = float(options.measurement_delay)
    record = read_record(args, "estimate")
    refuse_unused_drive(args, record, "estimate")
    drive = cfg.drive if record.motor_torque is not None else None
    progress = stage_printer("estimate")
    try:
        if args.method == "wave":
            from ..observers.wave import wave_record_estimate

            result = wave_record_estimate(
                record, cfg.plant, lowpass=args.lowpass, delay=args.delay or 0.0,
                torque_noise=options.torque_noise, speed_noise=options.speed_noise,
            )  # fmt: skip
        elif args.observer == "ukf":
            result = _ukf(record, cfg, options, calibration, calibrate, bit_law, args, progress)
        else:
            result = estimate_record(
                record,
                cfg.plant.lumped(),
                drive,
                method=args.method,
                bit_law=bit_law,
                calibration=calibration,
                calibrate=calibrate,
                delay=args.delay,
                options=options,
                max_gap=args.max_gap,
                gate=args.gate,
                progress=progress,
            )
    finally:
        progress.close()
    extra = {"config": args.config, "source": record.source, "repairs": list(record.repairs),
             "observer": args.observer, "options": dataclasses.asdict(options)}  # fmt: skip
    out, ep = write_record_estimate(
        out_path, result, episodes=args.episodes or episodes_path(out_path), extra=extra
    )
    if args.plot is not None:
        from ..plotting import plot_estimate

        plot_estimate(record, result, args.plot)
    c = result.calibration
    ssi = f"{result.ssi:.2f}" if math.isfinite(result.ssi) else "n/a"
    if args.method == "wave":
        m = result.metadata
        model = (f"wave, pipe impedance {m['impedance']:.5g} N m s/rad, travel time "
                 f"{m['travel_time']:.3g} s (no estimate within it of either end)")  # fmt: skip
    else:
        model = f"{args.method}, {c.bit_law} law, k_T = {c.stiffness:.5g} N m/rad"
    print(
        f"wrote {out} ({result.time.size} samples, {model}, delay {c.delay:.3g} s; "
        f"{result.episodes.shape[0]} stick episodes in {ep}; SSI {ssi})"
    )
    if result.status == "interrupted":
        print(
            "drillctl estimate: interrupted: the estimate up to there was written", file=sys.stderr
        )
        return 130
    return 0


def _ukf(record, cfg, options, calibration, calibrate, bit_law, args, progress):
    """The causal UKF on the calibrated string (no smoother, no delay compensation)."""
    import dataclasses

    import numpy as np

    from ..errors import ConfigError
    from ..metrics import STICK_SPEED_FRACTION
    from ..observers import estimate_bit_speed
    from ..observers.pipeline import RecordEstimate, calibrate_record, stick_summary

    drive = cfg.drive if record.motor_torque is not None else None
    lp = cfg.plant.lumped()
    if calibration is None and calibrate:
        calibration = calibrate_record(
            record, lp, drive, bit_law=bit_law, delay=args.delay, options=options,
            progress=lambda s: progress(s, 0, 0),
        )  # fmt: skip
    if calibration is not None:
        if (args.delay or calibration.delay) > 0:
            raise ConfigError("--observer ukf does not compensate a measurement delay; use ekf")
        lp = calibration.lumped(lp)
        law = calibration.bit_law if bit_law == "auto" else bit_law
        options = dataclasses.replace(options, bit_torque=law or options.bit_torque,
                                      torque_noise=calibration.torque_noise,
                                      speed_noise=max(calibration.speed_noise, 1e-6))  # fmt: skip
    from ..observers.calibration import Calibration

    cal = calibration or Calibration(
        stiffness=lp.k_T, stiffness_std=0.0, inertia=lp.J, inertia_std=0.0, tob_mean=lp.T0,
        tob_mean_std=0.0, bit_law=options.bit_torque, source=record.source,
    )  # fmt: skip
    est = estimate_bit_speed(record, lp, observer="ukf", options=options, drive=drive,
                             progress=lambda a, b: progress("estimate", a, b))  # fmt: skip
    w_ref = abs(float(np.nanmean(record.drive_speed)))
    prob, episodes, ssi, ssi_std = stick_summary(est.time, est.bit_speed, est.bit_speed_std, w_ref)
    thr = STICK_SPEED_FRACTION * w_ref
    flags = np.where(np.isnan(record.surface_torque), 1, 0) | np.where(
        np.isnan(record.drive_speed), 2, 0
    )
    return RecordEstimate(
        time=est.time, bit_speed=est.bit_speed, bit_speed_std=est.bit_speed_std,
        stick_probability=prob, flags=flags.astype(np.int64), states=est.states,
        state_labels=est.state_labels, episodes=episodes,
        ssi=ssi, ssi_std=ssi_std, stick_threshold=thr, calibration=cal, method="filter",
        metadata={"bit_law": options.bit_torque},
    )  # fmt: skip
