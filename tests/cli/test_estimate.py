"""``drillctl estimate`` and the recorded-data reader: every documented repair and refusal."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drillctl.cli import main
from drillctl.errors import DataError
from drillctl.observers import CsvFormat, DataRepairWarning, read_surface_csv
from drillctl.parameters import DrillstringParameters
from tests._cli import cli_fails as _fails

LP = DrillstringParameters().lumped()
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "estimate_example.csv"


@pytest.fixture(scope="module")
def recording() -> dict[str, np.ndarray]:
    """12 s of the torsional stick–slip at ω0 = 9 rad/s (scipy), sampled at 100 Hz, noisy."""
    J, kT, cv, T0, Tf, n, w0 = LP.J, LP.k_T, LP.c_v, LP.T0, LP.Tf, LP.n, 9.0

    def f(t, s):
        return [w0 - s[1], (kT * s[0] - cv * s[1] - (T0 + Tf * math.sin(n * s[2]))) / J, s[1]]

    t = np.round(np.arange(0.0, 12.0, 0.01), 10)
    sol = solve_ivp(f, (0.0, t[-1]), [0.0, 0.0, 0.0], t_eval=t, rtol=1e-10, atol=1e-10)
    rng = np.random.default_rng(11)
    return {
        "time": t,
        "surface_torque": kT * sol.y[0] + rng.normal(0, 40.0, t.size),
        "drive_speed": w0 + rng.normal(0, 0.01, t.size),
        "bit_speed": sol.y[1],
    }


def _write(path: Path, header: list[str], columns: list[np.ndarray]) -> Path:
    table = np.column_stack(columns)
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.12g")
    return path


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["estimate", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def _read_out(path: Path) -> np.ndarray:
    """time, bit_speed, bit_speed_std of an estimate CSV (and its other columns after)."""
    with path.open() as fh:
        assert fh.readline().strip() == "time,bit_speed,bit_speed_std,stick_probability,flag"
    return np.loadtxt(path, delimiter=",", skiprows=1)


def test_estimate_tracks_the_bit(tmp_path, capsys, recording) -> None:
    r = recording
    src = _write(
        tmp_path / "data.csv",
        ["time", "surface_torque", "drive_speed"],
        [r["time"], r["surface_torque"], r["drive_speed"]],
    )
    out = tmp_path / "est.csv"
    code, stdout, err = _run(capsys, str(src), "--out", str(out))
    assert code == 0, err
    assert err == "" and "1200 samples" in stdout
    est = _read_out(out)
    np.testing.assert_allclose(est[:, 0], r["time"])
    late = r["time"] > 4.0
    rms = np.sqrt(np.mean((est[late, 1] - r["bit_speed"][late]) ** 2))
    assert rms < 0.02 * 9.0  # the paper's law, recognised; the smoother
    assert np.all(est[:, 2] > 0)
    assert np.all((est[:, 3] >= 0) & (est[:, 3] <= 1)) and np.all(est[:, 4] == 0)
    meta = json.loads(Path(str(out) + ".json").read_text())
    assert meta["observer"] == "ekf" and meta["units"]["bit_speed"] == "rad/s"
    assert meta["method"] == "smoother" and meta["bit_law"] == "angle"
    assert meta["calibration"]["stiffness"] == pytest.approx(LP.k_T, rel=0.02)
    # the stick episodes: a table, and the same in the sidecar
    eps = np.loadtxt(tmp_path / "est.episodes.csv", delimiter=",", skiprows=1, ndmin=2)
    assert eps.shape[0] == meta["episodes"]["count"] >= 2
    np.testing.assert_allclose(eps[:, 2], eps[:, 1] - eps[:, 0], atol=2e-6)
    stuck = r["bit_speed"] < 0.9
    for a, b, _ in eps:
        assert np.mean(stuck[(r["time"] >= a) & (r["time"] <= b)]) > 0.8
    assert 0.5 < meta["ssi"] < 3.0


def test_units_and_column_names(tmp_path, capsys, recording) -> None:
    """The same signals in kN·m and rpm under other names give the same estimate."""
    r = recording
    si = _write(
        tmp_path / "si.csv",
        ["time", "surface_torque", "drive_speed"],
        [r["time"], r["surface_torque"], r["drive_speed"]],
    )
    other = _write(
        tmp_path / "other.csv",
        ["t_s", "rpm", "torque_kNm"],
        [r["time"], r["drive_speed"] * 60 / (2 * math.pi), r["surface_torque"] / 1e3],
    )
    _run(capsys, str(si), "--out", str(tmp_path / "a.csv"))
    code, _, err = _run(
        capsys, str(other), "--out", str(tmp_path / "b.csv"),
        "--time-col", "t_s", "--torque-col", "torque_kNm", "--speed-col", "rpm",
        "--torque-unit", "kN*m", "--speed-unit", "rpm",
    )  # fmt: skip
    assert code == 0, err
    np.testing.assert_allclose(
        _read_out(tmp_path / "b.csv"), _read_out(tmp_path / "a.csv"), rtol=1e-7, atol=1e-7
    )


def test_ukf_and_config(tmp_path, capsys, recording) -> None:
    r = recording
    src = _write(
        tmp_path / "d.csv",
        ["time", "surface_torque", "drive_speed"],
        [r["time"][:300], r["surface_torque"][:300], r["drive_speed"][:300]],
    )
    cfg = tmp_path / "c.toml"
    cfg.write_text('[observer]\nbit_torque = "random_walk"\ntorque_noise = 80.0\n')
    code, _, err = _run(
        capsys,
        str(src),
        "--out",
        str(tmp_path / "o.csv"),
        "--observer",
        "ukf",
        "--method",
        "filter",
        "--config",
        str(cfg),
    )
    assert code == 0, err
    meta = json.loads((tmp_path / "o.csv.json").read_text())
    assert meta["observer"] == "ukf" and meta["options"]["bit_torque"] == "random_walk"
    cfg.write_text("[observer]\nnoise = 1.0\n")
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "o.csv"), "--config", str(cfg))
    assert code == 2 and "unknown key noise in [observer]" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", "empty file"),
        (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe", "not UTF-8"),
        (b'{"time": [0, 1], "surface_torque": [1, 2]}\n', "not a CSV table"),
        (b"time,surface_torque\n0,1\n0.01,2\n0.02,3\n", "missing column 'drive_speed'"),
        (
            b"time,surface_torque,drive_speed\n0,1,9\n0.01,x,9\n0.02,3,9\n",
            "line 3, column 'surface_torque'",
        ),
        (b"time,surface_torque,drive_speed\n0,1,9\n0.01,2\n0.02,3,9\n", "line 3 has 2 fields"),
        (b"time,surface_torque,drive_speed\n0,1,9\n0.01,2,9\n", "expected at least 3"),
        (b"time,surface_torque,drive_speed\n0,1,9\n,2,9\n0.02,3,9\n0.03,3,9\n", "line 3: time"),
        (
            b"time,surface_torque,drive_speed\n0,1,9\n0.01,2,9\n0.01,5,9\n0.02,3,9\n",
            "lines 3 and 4 have the same time",
        ),
    ],
    ids=[
        "empty", "binary", "json", "missing-column", "not-a-number", "ragged", "too-short",
        "no-time", "conflicting-duplicate",
    ],
)  # fmt: skip
def test_refused_files_give_one_line_errors(tmp_path, capsys, content, message) -> None:
    src = tmp_path / "bad.csv"
    src.write_bytes(content)
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "o.csv"))
    assert code == 2
    assert message in err, err
    assert err.count("\n") == 1 and err.startswith("drillctl estimate: error:")
    assert not (tmp_path / "o.csv").exists()


def test_missing_file(tmp_path, capsys) -> None:
    code, _, err = _run(capsys, str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o.csv"))
    assert code == 2 and "not found" in err


def _records(recording, n=400):
    r = recording
    return r["time"][:n].copy(), r["surface_torque"][:n].copy(), r["drive_speed"][:n].copy()


def test_unsorted_rows_are_sorted_with_a_warning(tmp_path, capsys, recording) -> None:
    t, q, w = _records(recording)
    header = ["time", "surface_torque", "drive_speed"]
    ok = _write(tmp_path / "ok.csv", header, [t, q, w])
    perm = np.random.default_rng(0).permutation(t.size)
    shuffled = _write(tmp_path / "sh.csv", header, [t[perm], q[perm], w[perm]])
    with pytest.warns(DataRepairWarning, match="not in time order"):
        rec = read_surface_csv(shuffled)
    np.testing.assert_array_equal(rec.time, t)
    _run(capsys, str(ok), "--out", str(tmp_path / "a.csv"))
    code, _, err = _run(capsys, str(shuffled), "--out", str(tmp_path / "b.csv"))
    assert code == 0 and "warning" in err and "sorted by time" in err
    np.testing.assert_array_equal(_read_out(tmp_path / "a.csv"), _read_out(tmp_path / "b.csv"))


def test_identical_duplicates_are_dropped(tmp_path, recording) -> None:
    t, q, w = _records(recording)
    idx = np.sort(np.concatenate([np.arange(t.size), [10, 10, 200]]))
    src = _write(
        tmp_path / "dup.csv", ["time", "surface_torque", "drive_speed"], [t[idx], q[idx], w[idx]]
    )
    with pytest.warns(DataRepairWarning, match="3 duplicated rows dropped"):
        rec = read_surface_csv(src)
    np.testing.assert_array_equal(rec.time, t)


def test_missing_values_are_predicted_through(tmp_path, capsys, recording) -> None:
    t, q, w = _records(recording)
    q[300:320] = np.nan
    w[350] = np.nan
    src = _write(tmp_path / "nan.csv", ["time", "surface_torque", "drive_speed"], [t, q, w])
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "o.csv"), "--method", "filter")
    assert code == 0 and "21 samples with a missing value" in err
    est = _read_out(tmp_path / "o.csv")
    assert np.all(np.isfinite(est))
    assert np.all(est[300:320, 4].astype(int) & 1) and est[350, 4] == 2
    # without torque the bit is dead-reckoned: its uncertainty grows through the dropout
    # and shrinks again once the torque is back
    before, during, after = est[299, 2], est[300:320, 2].max(), est[370, 2]
    assert during > 1.5 * before
    assert after < 0.7 * during
    # the smoother bridges the dropout from both sides: less sure inside it, surer than the
    # filter at its end
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "s.csv"))
    sm = _read_out(tmp_path / "s.csv")
    assert sm[300:320, 2].max() > sm[299, 2]
    assert sm[300:320, 2].max() < during


def test_gap_restarts_the_filter_or_is_bridged(tmp_path, capsys, recording) -> None:
    """A gap longer than --max-gap (default 10 × the median interval) restarts the filter and
    is flagged; a longer --max-gap predicts through it."""
    t, q, w = _records(recording)
    keep = (t < 1.0) | (t > 1.5)
    src = _write(
        tmp_path / "gap.csv", ["time", "surface_torque", "drive_speed"], [t[keep], q[keep], w[keep]]
    )
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "o.csv"))
    assert code == 0, err
    est = _read_out(tmp_path / "o.csv")
    restart = np.flatnonzero(est[:, 4].astype(int) & 16)
    assert est[restart, 0].tolist() == pytest.approx([t[keep][t[keep] > 1.5][0]])
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "b.csv"), "--max-gap", "1.0")
    assert code == 0, err
    assert not (_read_out(tmp_path / "b.csv")[:, 4].astype(int) & 16).any()


def test_infinite_and_spiked_samples_are_flagged(tmp_path, capsys, recording) -> None:
    """An infinite cell is a bad sample (missing, flagged); a spike is rejected (flagged)."""
    t, q, w = _records(recording)
    q[150] = np.inf
    q[250] += 30000.0
    src = _write(tmp_path / "bad.csv", ["time", "surface_torque", "drive_speed"], [t, q, w])
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "o.csv"))
    assert code == 0 and "infinite value (first on line 152)" in err
    flags = _read_out(tmp_path / "o.csv")[:, 4].astype(int)
    assert flags[150] & 1 and flags[250] & 4
    assert np.count_nonzero(flags) == 2


def test_non_uniform_sampling_is_accepted(tmp_path, capsys, recording) -> None:
    """Jittered sample times (±30 % of the period): the filter discretises each interval."""
    r = recording
    rng = np.random.default_rng(12)
    pick = np.sort(rng.choice(r["time"].size, size=r["time"].size // 2, replace=False))
    src = _write(
        tmp_path / "nu.csv",
        ["time", "surface_torque", "drive_speed"],
        [r["time"][pick], r["surface_torque"][pick], r["drive_speed"][pick]],
    )
    code, _, err = _run(capsys, str(src), "--out", str(tmp_path / "o.csv"), "--max-gap", "0.2")
    assert code == 0, err
    est = _read_out(tmp_path / "o.csv")
    late = est[:, 0] > 4.0
    truth = r["bit_speed"][pick][late]
    assert np.sqrt(np.mean((est[late, 1] - truth) ** 2)) < 0.08 * 9.0


def test_format_validation() -> None:
    with pytest.raises(ValueError, match="torque_unit"):
        CsvFormat(torque_unit="lbf*ft")
    with pytest.raises(ValueError, match="column names must differ"):
        CsvFormat(torque_col="time")


def test_motor_torque_column_needs_drive_table(tmp_path, capsys, recording) -> None:
    t, q, w = _records(recording, 200)
    src = _write(tmp_path / "m.csv", ["time", "surface_torque", "drive_speed", "u"], [t, q, w, q])
    code, _, err = _run(
        capsys, str(src), "--out", str(tmp_path / "o.csv"), "--motor-torque-col", "u"
    )
    assert code == 0, err  # [drive] defaults to DriveParameters()
    with pytest.raises(DataError, match="missing column 'motor'"):
        read_surface_csv(src, CsvFormat(motor_torque_col="motor"))


@pytest.mark.skipif(not EXAMPLE.exists(), reason="examples/estimate_example.csv not generated")
def test_shipped_example(tmp_path, capsys) -> None:
    """The example file (full coupled plant, ω0 = 9 rad/s from rest, 1 % / 0.01 rad/s noise,
    made by examples/make_estimate_example.py): RMS error below 5 % of ω0 after 5 s."""
    code, _, err = _run(capsys, str(EXAMPLE), "--out", str(tmp_path / "o.csv"))
    assert code == 0, err
    est = _read_out(tmp_path / "o.csv")
    truth = np.loadtxt(EXAMPLE, delimiter=",", skiprows=1, usecols=3)
    late = est[:, 0] > 5.0
    assert np.sqrt(np.mean((est[late, 1] - truth[late]) ** 2)) < 0.05 * 9.0


# ---- the new-user QA tests of this module (from tests/test_newuser_qa.py)
@pytest.mark.parametrize(
    ("scale", "needle"), [(1000.0, "sample interval 10 s"), (100.0, "torsional periods")]
)
def test_estimate_with_time_in_the_wrong_unit_is_an_error_not_nan(
    capsys, tmp_path, scale, needle
) -> None:
    """Before: a recording with its time column in ms (10 ms read as 10 s, longer than
    the 3.6-s torsional period) or cs (1 s) ran: the filter diverged to 1e125, then NaN,
    and 'wrote est.csv' was reported as success.  Now: refused up front when the
    interval aliases the torsional mode, or when the torque oscillates far slower than any
    stick-slip of the configured string (the self-calibrating estimate would otherwise fit
    the slowed record without diverging)."""
    rows = EXAMPLE.read_text().splitlines()
    header, body = rows[0], rows[1:]
    scaled = [",".join([f"{float(r.split(',')[0]) * scale:g}", *r.split(",")[1:]]) for r in body]
    data = tmp_path / "ms.csv"
    data.write_text("\n".join([header, *scaled]) + "\n")
    out = tmp_path / "est.csv"
    _fails(capsys, ["estimate", str(data), "--out", str(out)], needle, "in seconds")
    assert not out.exists()


def test_estimate_output_is_not_left_half_written(tmp_path, monkeypatch) -> None:
    """Before: write_estimate_csv wrote the CSV in place: a failure midway (full disk,
    Ctrl-C) left a truncated estimate under the final name."""
    from drillctl.observers import (
        CsvFormat,
        estimate_bit_speed,
        read_surface_csv,
        write_estimate_csv,
    )
    from drillctl.parameters import DrillstringParameters

    record = read_surface_csv(EXAMPLE, CsvFormat())
    res = estimate_bit_speed(record, DrillstringParameters().lumped())
    target = tmp_path / "est.csv"
    target.write_text("previous estimate")

    def broken(path, *args, **kwargs):
        with open(path, "w") as fh:
            fh.write("time,bit")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savetxt", broken)
    with pytest.raises(DataError, match="No space"):
        write_estimate_csv(target, res)
    assert target.read_text() == "previous estimate"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.csv"]


@pytest.mark.parametrize(
    "units",
    [["--torque-unit", "kN*m", "--speed-unit", "rpm"], ["--torque-unit", "kN*m"]],
)
def test_estimate_in_the_wrong_units_is_not_reported_as_success(capsys, tmp_path, units) -> None:
    """Before: the README's `--torque-unit kN*m --speed-unit rpm` on the N·m, rad/s example
    wrote bit speeds of ±15 000 rad/s (drive speed 0.94 rad/s after the rpm conversion)
    and reported 'wrote estimate.csv'."""
    out = tmp_path / "est.csv"
    _fails(capsys, ["estimate", str(EXAMPLE), "--out", str(out), *units], "--torque-unit")
    assert not out.exists()


def test_estimate_reads_the_csv_that_simulate_writes(capsys, tmp_path) -> None:
    """Before: `drillctl simulate --out run.csv` writes a units row under the header, and
    `drillctl estimate run.csv` stopped at it ("line 2, column 'time': expected a number,
    found '[s]'"), so simulated data could not be fed to the estimator.  Now the units
    row is read: skipped when it agrees with --torque-unit/--speed-unit, an error when not.
    And the file is read as it is, as the README says (before: it needed ``--speed-col
    omega_d``; the CSV now holds the surface channels under their measurement names,
    ``surface_torque`` and ``drive_speed``).  The estimate of the simulated run must follow
    its true bit speed."""
    run = tmp_path / "run.csv"
    assert main(["simulate", "--w0", "9", "--t-end", "20", "--out", str(run)]) == 0
    out = tmp_path / "est.csv"
    argv = ["estimate", str(run), "--out", str(out)]
    assert main(argv) == 0
    capsys.readouterr()
    est = np.loadtxt(out, delimiter=",", skiprows=1)
    true = np.genfromtxt(run, delimiter=",", skip_header=2)
    header = run.read_text().splitlines()[0].split(",")
    bit = true[:, header.index("bit_speed")]
    late = est[:, 0] >= 10.0
    rms = np.sqrt(np.mean((est[late, 1] - bit[late]) ** 2))
    assert rms < 0.05 * 9.0, rms
    _fails(capsys, [*argv, "--torque-unit", "kN*m"], "surface_torque", "[N m]", "--torque-unit")


def test_method_wave_reads_the_bit_of_a_long_string_through_its_waves(tmp_path, capsys) -> None:
    """A 3-km field string (40 elements, a bit that sticks) recorded by `drillctl
    simulate`: `--method wave` (d'Alembert from the [plant] pipe, nothing fitted) gets the
    bit speed within 3 % of ω0, where a one-spring model reads the pipe's waves as bit
    motion (the smoother: ≈ 29 % on this record, studies/distributed_pipe)."""
    import csv

    cfg = tmp_path / "field.toml"
    cfg.write_text('[plant]\npreset = "field-3000m"\nwob_mean = 150e3\n')
    rec = tmp_path / "rec.csv"
    assert main(["simulate", "--config", str(cfg), "--w0", "5", "--t-end", "60",
                 "--out", str(rec)]) == 0  # fmt: skip
    out = tmp_path / "wave.csv"
    argv = ["estimate", str(rec), "--config", str(cfg), "--method", "wave"]
    assert main([*argv, "--lowpass", "20", "--out", str(out)]) == 0
    out_text, err = capsys.readouterr()
    assert "wave, pipe impedance" in out_text and "warning" not in err
    # a one-mode estimate of the same distributed string says what it cannot see
    one_mode = ["--method", "filter", "--calibrate", "off", "--out", str(tmp_path / "f.csv")]
    # (here the uncalibrated filter even runs away, and is refused as implausible)
    assert main([*argv[:-2], *one_mode]) in (0, 2)
    line = capsys.readouterr().err.strip().splitlines()[0]
    assert line.startswith("drillctl estimate: warning: the [plant] pipe is distributed (")
    assert "consider --method wave" in line
    with open(rec) as f:
        rows = csv.reader(f)
        head = next(rows)
        next(rows)  # units
        data = np.array([[float(x) for x in row] for row in rows])
    t, w = data[:, head.index("time")], data[:, head.index("phidot")]
    est = np.genfromtxt(out, delimiter=",", names=True)
    we = np.interp(t, est["time"], est["bit_speed"])
    keep = (t > 10) & np.isfinite(we)
    assert keep.sum() > 0.7 * t.size  # NaN only within L/c of the ends
    assert np.sqrt(np.mean((we[keep] - w[keep]) ** 2)) < 0.03 * 5.0
    assert np.all(np.isnan(est["bit_speed"][:10]))  # no estimate before a wave came back
    episodes = np.genfromtxt(tmp_path / "wave.episodes.csv", delimiter=",", names=True)
    assert episodes.size >= 3  # the bit sticks every cycle
    _fails(capsys, [*argv, "--calibrate", "on", "--out", str(tmp_path / "a.csv")], "--calibrate")
    _fails(capsys, [*argv, "--lowpass", "-1", "--out", str(tmp_path / "b.csv")], "--lowpass")
    _fails(capsys, [*argv[:-1], "smoother", "--lowpass", "20", "--out", str(tmp_path / "c.csv")],
           "--lowpass", "--method wave")  # fmt: skip
