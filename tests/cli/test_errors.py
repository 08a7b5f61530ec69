"""Bad input at the command line: one line on stderr naming the parameter, exit status 2.

And ``drillctl --help`` stays light: building the parser imports none of the heavy
libraries (checked in a fresh interpreter, where nothing else has imported them).
"""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from drillctl.cli import main
from drillctl.controllers import make_controller
from drillctl.errors import ConfigError, DataError
from drillctl.linear import critical_speeds, write_chart
from drillctl.observers import make_observer
from drillctl.parameters import DrillstringParameters, DriveParameters
from tests._cli import EXAMPLE
from tests._cli import cli_fails as _fails

HEAVY = ("numba", "casadi", "matplotlib", "dask", "control", "filterpy", "xarray")


def test_help_imports_no_heavy_library() -> None:
    code = (
        "import drillctl.cli, sys; drillctl.cli.build_parser(); "
        f"print(sorted(m for m in sys.modules if m.split('.')[0] in {set(HEAVY)!r}))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]", res.stdout
    # nor the sweep engine, store and progress bar behind `drillctl sweep`'s parser
    code = (
        "import drillctl.cli, sys; drillctl.cli.build_parser(); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'tqdm' "
        "or m in ('drillctl.sweep.engine', 'drillctl.sweep.store')))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]", res.stdout
    code = "import sys; from drillctl.cli import main; sys.exit(main(['--help']))"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for command in ("params", "linearize", "stability-chart", "estimate"):
        assert command in res.stdout


# ------------------------------------------------------------------ stability-chart
def test_chart_into_a_missing_directory_fails_before_computing(tmp_path, capsys) -> None:
    out = tmp_path / "missing" / "chart.nc"
    _fails(capsys, ["stability-chart", "--out", str(out), "--n-w0", "3", "--n-eps", "2"],
           "--out", "existing directory")  # fmt: skip
    assert not out.parent.exists()


def test_chart_onto_a_directory(tmp_path, capsys) -> None:
    _fails(capsys, ["stability-chart", "--out", str(tmp_path), "--n-w0", "3", "--n-eps", "2"],
           "--out", "found a directory")  # fmt: skip


def test_chart_plot_format_and_directory_checked_first(tmp_path, capsys) -> None:
    nc = tmp_path / "c.nc"
    base = ["stability-chart", "--kind", "speed", "--n-w0", "3", "--out", str(nc)]
    _fails(capsys, [*base, "--plot", str(tmp_path / "c.pngx")], "plot", ".png")
    _fails(capsys, [*base, "--plot", str(tmp_path / "no" / "c.png")], "plot", "existing directory")
    assert not nc.exists()  # nothing computed, nothing written


def test_chart_rejects_nan_depth_by_name(tmp_path, capsys) -> None:
    argv = ["stability-chart", "--out", str(tmp_path / "c.nc"), "--n-w0", "3", "--n-eps", "2"]
    _fails(capsys, [*argv, "--eps-max", "nan"], "--eps-max", "finite", "'nan'")
    argv = ["stability-chart", "--kind", "bit", "--out", str(tmp_path / "c.nc"), "--n-w0", "3"]
    _fails(capsys, [*argv, "--n-tf", "2", "--n-ff", "2", "--ff-max", "nan"], "--ff-max")


def test_chart_orbit_only_with_speed_kind(tmp_path, capsys) -> None:
    argv = ["stability-chart", "--out", str(tmp_path / "c.nc"), "--n-w0", "3", "--n-eps", "2"]
    _fails(capsys, [*argv, "--orbit"], "orbit", "speed")


def test_chart_grid_too_large_is_refused_not_allocated(tmp_path, capsys) -> None:
    argv = ["stability-chart", "--out", str(tmp_path / "c.nc"), "--n-w0", str(10**9)]
    _fails(capsys, argv, "chart grid", "at most")


def test_chart_overwrites_an_existing_file(tmp_path, capsys) -> None:
    nc = tmp_path / "c.nc"
    nc.write_text("old")
    argv = ["stability-chart", "--kind", "speed", "--n-w0", "3", "--out", str(nc)]
    assert main(argv) == 0
    capsys.readouterr()
    assert nc.read_bytes()[:4] == b"\x89HDF"  # NetCDF-4 replaced the text


def test_write_chart_grid_counts_are_whole_numbers(tmp_path) -> None:
    p = DrillstringParameters()
    with pytest.raises(ConfigError, match="w0 num"):
        write_chart(p, tmp_path / "c.nc", kind="speed", w0=(4.0, 16.0, 2.5))  # type: ignore[arg-type]


# ------------------------------------------------------------------------ linearize
def test_linearize_range_without_critical_speed_says_so(capsys) -> None:
    assert main(["linearize", "--w0", "8", "--w0-min", "20", "--w0-max", "21"]) == 0
    out = capsys.readouterr().out
    assert out.rstrip().endswith("none (no forced resonance or parametric tongue in this range)")
    assert critical_speeds(DrillstringParameters(), 20.0, 21.0) == []


@pytest.mark.parametrize(
    ("argv", "needles"),
    [
        (["--w0", "nan"], ("--w0", "finite", "'nan'")),
        (["--w0", "0"], ("--w0", "> 0")),
        (["--w0", "8", "--w0-min", "16", "--w0-max", "4"], ("w0_min, w0_max",)),
        (["--w0", "8", "--damping-ratio", "1.5"], ("--damping-ratio", ">= 0 and < 1")),
        (["--w0", "8", "--whirl-amplitude", "-1"], ("--whirl-amplitude", ">= 0")),
        (["--w0", "eight"], ("--w0", "a finite number", "'eight'")),
    ],
)
def test_linearize_bad_values(capsys, argv, needles) -> None:
    _fails(capsys, ["linearize", *argv], *needles)


def test_critical_speeds_grid_needs_two_points() -> None:
    with pytest.raises(ConfigError, match="n_grid = 0"):
        critical_speeds(DrillstringParameters(), 4.0, 16.0, n_grid=0)


# ------------------------------------------------------------------------- estimate
def test_estimate_all_nan_column_is_an_error(tmp_path, capsys) -> None:
    lines = EXAMPLE.read_text().splitlines()
    header = lines[0].split(",")
    col = header.index("surface_torque")
    rows = [r.split(",") for r in lines[1:]]
    for r in rows:
        r[col] = "nan"
    path = tmp_path / "nan.csv"
    path.write_text("\n".join([lines[0], *(",".join(r) for r in rows)]) + "\n")
    _fails(capsys, ["estimate", str(path), "--out", str(tmp_path / "e.csv")],
           "'surface_torque'", "no values")  # fmt: skip
    assert not (tmp_path / "e.csv").exists()


def test_estimate_output_directory_checked_before_the_run(tmp_path, capsys) -> None:
    out = tmp_path / "missing" / "e.csv"
    _fails(capsys, ["estimate", str(EXAMPLE), "--out", str(out)], "--out", "existing directory")
    _fails(capsys, ["estimate", str(EXAMPLE), "--out", str(tmp_path)], "--out", "directory")


def test_estimate_units_rpm_and_kNm_give_the_same_estimate(tmp_path, capsys) -> None:
    data = np.genfromtxt(EXAMPLE, delimiter=",", names=True)
    si = tmp_path / "si.csv"
    scaled = tmp_path / "scaled.csv"
    cols = ("time", "surface_torque", "drive_speed")
    np.savetxt(si, np.column_stack([data[c] for c in cols]), delimiter=",",
               header=",".join(cols), comments="", fmt="%.15g")  # fmt: skip
    table = np.column_stack(
        [data["time"], data["surface_torque"] / 1e3, data["drive_speed"] * 30.0 / math.pi]
    )
    np.savetxt(scaled, table, delimiter=",", header=",".join(cols), comments="", fmt="%.15g")
    assert main(["estimate", str(si), "--out", str(tmp_path / "a.csv")]) == 0
    argv = ["estimate", str(scaled), "--out", str(tmp_path / "b.csv"), "--torque-unit", "kN*m"]
    assert main([*argv, "--speed-unit", "rpm"]) == 0
    capsys.readouterr()
    a = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=1)
    b = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(b, a, rtol=1e-7, atol=1e-9)
    meta = json.loads((tmp_path / "b.csv.json").read_text())
    assert meta["units"]["bit_speed"] == "rad/s"


def test_estimate_reports_progress(tmp_path) -> None:
    from drillctl.observers import estimate_bit_speed, read_surface_csv

    record = read_surface_csv(EXAMPLE)
    seen: list[tuple[int, int]] = []
    estimate_bit_speed(
        record, DrillstringParameters().lumped(), progress=lambda d, n: seen.append((d, n))
    )
    n = record.time.size
    assert seen[-1] == (n, n)
    assert 50 <= len(seen) <= 110
    assert all(b[0] >= a[0] for a, b in itertools.pairwise(seen))


# ---------------------------------------------------------------------- Python APIs
@pytest.mark.parametrize("value", [0.0, -0.01, math.nan, math.inf])
def test_controller_sample_time_must_be_a_finite_period(value) -> None:
    with pytest.raises(ConfigError, match="sample_time"):
        make_controller("pi", DrillstringParameters(), DriveParameters(), sample_time=value)


def test_observer_accepts_drillstring_parameters_and_names_bad_types() -> None:
    p = DrillstringParameters()
    a = make_observer("ekf", p)
    b = make_observer("ekf", p.lumped())
    y = np.array([p.lumped().T0, 8.0])
    np.testing.assert_array_equal(a.step(0.0, y), b.step(0.0, y))
    with pytest.raises(ConfigError, match="lumped = dict"):
        make_observer("ekf", {"J": 1.0})
    with pytest.raises(ConfigError, match="drive = str"):
        make_observer("ukf", p, "drive")


def test_observer_nan_covariance_message_says_nan() -> None:
    n = len(make_observer("ekf", DrillstringParameters()).state_labels)
    P0 = np.eye(n)
    P0[1, 1] = math.nan
    with pytest.raises(ConfigError, match="P0 must be finite, found 1 nan/inf"):
        make_observer("ekf", DrillstringParameters(), P0=P0)


def test_data_errors_are_value_errors() -> None:
    assert issubclass(DataError, ValueError) and issubclass(ConfigError, ValueError)


def test_linear_law_controller_names_bad_measurements():
    from drillctl import DataError, DrillstringParameters, DriveParameters

    c = make_controller("pi", DrillstringParameters(), DriveParameters())
    with pytest.raises(DataError, match="expected 4 measurements"):
        c.step(0.0, np.zeros(2), 9.0)
    with pytest.raises(DataError, match="drive_speed"):
        c.step(0.0, np.array([4e3, np.nan, 9.0, 3.0]), 9.0)
    # a good sample still works after the refusals
    assert np.isfinite(c.step(0.0, np.array([4e3, 9.0, 9.0, 3.0]), 9.0))


def test_a_library_warning_is_one_line_naming_the_command(capsys, tmp_path) -> None:
    """Found by tests/cli/test_fuzz.py: ``[plant] wob_amplitude = 1e308`` printed Python's
    two-line warning (a source path, then the source line) before the error; drillctl's
    own warnings are one line ``drillctl CMD: warning: ...``, each message once."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[plant]\nwob_amplitude = 7e5\n")  # ε > 1: momentarily buckled
    assert main(["params", "--config", str(cfg)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drillctl params: warning: k(φ) = k0 (1 - ε sin nφ)")
