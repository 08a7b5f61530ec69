"""What a demanding new user runs into: bad input anywhere gives a one-line error naming
the parameter (never a traceback), nothing runs for minutes before a path is found
unusable, no file is left half-written, and nonsense is not reported as success.

Each test here was written against a defect found by trying the CLI and the API on
cases no issue named; the docstring says what happened before.
"""

from __future__ import annotations

import numpy as np
import pytest

from drillctl.cli import main
from drillctl.errors import DataError
from drillctl.simulate import Scenario, simulate


def _fails(capsys, argv: list[str], *needles: str) -> str:
    """Run the CLI, expect exit 2 and a one-line message containing every needle."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors exit from parse_args
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------ simulate: output paths


@pytest.mark.parametrize(
    ("option", "name", "needles"),
    [
        ("--out", "missing/run.nc", ("--out", "missing")),
        ("--out", "missing/run.csv", ("--out", "missing")),
        ("--plot", "missing/run.png", ("--plot", "missing")),
        ("--plot", "run.xyz", ("--plot", ".png")),
    ],
)
def test_simulate_refuses_an_unusable_output_path_before_running(
    capsys, tmp_path, monkeypatch, option, name, needles
) -> None:
    """Before: the run went through, then h5py/numpy/matplotlib raised a traceback."""
    import drillctl.simulate as sim_module

    def must_not_run(*args, **kwargs):
        raise AssertionError("the simulation ran before the output path was checked")

    monkeypatch.setattr(sim_module, "simulate", must_not_run)
    _fails(capsys, ["simulate", "--t-end", "1", option, str(tmp_path / name)], *needles)


@pytest.mark.parametrize("suffix", [".nc", ".csv"])
def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch, suffix) -> None:
    """Before: the file was written in place, so an error (or Ctrl-C) midway left a
    truncated file under the final name."""
    res = simulate(scenario=Scenario(t_end=0.5))
    target = tmp_path / f"run{suffix}"
    target.write_text("previous result")

    def broken(*args, **kwargs):
        # write a little, then fail as a full disk would
        path = args[0] if suffix == ".csv" else args[1]
        with open(path, "w") as fh:
            fh.write("partial")
        raise OSError(28, "No space left on device")

    if suffix == ".csv":
        monkeypatch.setattr(np, "savetxt", broken)
        with pytest.raises(DataError, match="No space"):
            res.to_csv(target)
    else:
        import xarray as xr

        monkeypatch.setattr(xr.Dataset, "to_netcdf", lambda self, path, **kw: broken(self, path))
        with pytest.raises(DataError, match="No space"):
            res.to_netcdf(target)
    assert target.read_text() == "previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]
