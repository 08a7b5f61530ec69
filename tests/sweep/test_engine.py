"""Sweep engine: study validation, case ids, the store, resume, failures, regimes, CLI.

The engine is exercised with the deterministic stand-in runner of
``tests/sweep/fake_runner.py`` (closed-form metrics), so every stored value can be checked
against its formula; the real simulator is exercised in ``test_sweep_e2e.py``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from drillctl.cli import main
from drillctl.errors import ConfigError
from drillctl.sweep import (
    Study,
    case_id,
    iter_cells,
    journal_path,
    open_store,
    parse_axis,
    regime_label,
    run_sweep,
    unique_cases,
)
from drillctl.sweep import regimes as rg
from tests._cli import cli_fails
from tests._cli import cli_fails as _fails
from tests.sweep import fake_runner as fake

FAKE = "tests.sweep.fake_runner:fake_run"


def small_study(**axes):
    axes = axes or {"w0": [6.0, 9.0, 14.0], "wr": [1.0, 3.0]}
    return Study.from_mapping(
        {
            "study": {"name": "t", "controllers": ["open-loop", "pi"]},
            "scenario": {"wa": 0.5, "wr": 1.0, "t_end": 10.0},
            "axes": axes,
        }
    )


# --------------------------------------------------------------------- study file
@pytest.mark.parametrize(
    ("data", "words"),
    [
        ({"scenario": {"w_0": 9}}, ["w_0", "[scenario]", "allowed keys", "t_end"]),
        ({"studyy": {}}, ["[studyy]", "the study file", "allowed tables", "[axes]"]),
        ({"axes": {"omega": [1, 2]}}, ["omega", "w0", "plant.FIELD"]),
        ({"axes": {"plant.mu": [0.1]}}, ["mu", "friction_coefficient"]),
        ({"axes": {"w0": {"start": 6, "stop": 5, "count": 3}}}, ["axes.w0.stop", "> start"]),
        ({"axes": {"w0": {"start": 6, "stop": 9, "count": 0}}}, ["axes.w0.count"]),
        ({"axes": {"w0": {"start": 6, "stop": 9, "cnt": 3}}}, ["cnt", "count"]),
        ({"axes": {"w0": [6, 6]}}, ["distinct"]),
        ({"axes": {"w0": [-1, 6]}}, ["axis w0 = -1", "table_speed (w0) = -1.0", ">= 0 rad/s"]),
        ({"scenario": {"t_end": 10, "metric_window": [5, 20]}}, ["metric_window", "t_end = 10"]),
        ({"scenario": {"initial": "moving"}}, ["initial", "rest", "steady"]),
        ({"controller": {"pi": {"bandwidth": 1}}}, ["pi", "controllers"]),
        ({"study": {"controllers": ["pid"]}}, ["pid", "open-loop", "softspeed"]),
        ({"study": {"controllers": ["pi"]}, "controller": {"pi": {"kp": 1}}}, ["kp", "bandwidth"]),
        (
            {"study": {"controllers": ["pi"]}, "axes": {"controller.pi.kp": [1]}},
            ["kp", "bandwidth"],
        ),
        ({"simulation": {"rtoll": 1e-6}}, ["rtoll", "rtol"]),
        ({"study": {"controllers": ["pi"]}, "axes": {"controller.lqr.q": [1]}}, ["lqr", "pi"]),
        ({"axes": {"plant.eccentricity": [0.01, 0.5]}}, ["eccentricity = 0.5", "clearance"]),
    ],
)
def test_bad_study_names_the_key_and_the_allowed_set(data, words):
    with pytest.raises(ConfigError) as err:
        Study.from_mapping(data)
    for w in words:
        assert w in str(err.value)


def test_axis_specs():
    a = parse_axis("w0", "6:15:10")
    assert a.values == tuple(float(v) for v in range(6, 16))  # exact, no 6.999999
    assert parse_axis("wr", "0.5,1,2").values == (0.5, 1, 2)
    assert parse_axis("wr", {"start": 0.1, "stop": 0.3, "count": 3}).values == (0.1, 0.2, 0.3)
    with pytest.raises(ConfigError, match="start:stop:count"):
        parse_axis("w0", "6:15")


def test_study_round_trips_through_its_dict(tmp_path):
    st = small_study()
    again = Study.from_mapping(json.loads(json.dumps(st.to_dict())))
    assert [c.case_id for c in iter_cells(again)] == [c.case_id for c in iter_cells(st)]


# ------------------------------------------------------------------------ case ids
def test_case_ids_follow_content_not_position():
    def ids(**axes):
        return {
            c.spec["scenario"]["table_speed"]: c.case_id for c in iter_cells(small_study(**axes))
        }

    base = ids(w0=[6.0, 9.0])
    moved = ids(w0=[9.0, 6, 12.0])
    assert set(base.items()) <= set(moved.items())  # same case, same id; int 6 == float 6.0
    other = Study.from_mapping({"axes": {"w0": [6.0]}, "plant": {"friction_coefficient": 0.2}})
    default = Study.from_mapping({"axes": {"w0": [6.0]}})
    assert next(iter_cells(other)).case_id != next(iter_cells(default)).case_id
    spec = next(iter_cells(default)).spec
    assert len(spec["plant"]) > 20  # the full plant, not just the overrides
    assert case_id(spec) == case_id(json.loads(json.dumps(spec)))


def test_gain_axis_of_one_controller_does_not_multiply_the_others():
    st = Study.from_mapping(
        {
            "study": {"controllers": ["open-loop", "pi"]},
            "axes": {"w0": [6.0, 7.0], "controller.pi.bandwidth": [1.0, 2.0, 3.0]},
        }
    )
    assert st.n_cells == 12
    # open loop: 2 distinct cases (kp does not apply), pi: 2 x 3
    assert len(list(unique_cases(st))) == 2 + 6


# ----------------------------------------------------------------- store contents
def test_store_holds_closed_form_metrics_failures_units_and_provenance(tmp_path):
    st = small_study()
    out = tmp_path / "s.zarr"
    summary = run_sweep(st, out, runner=FAKE, workers=2, progress=False)
    assert (summary.n_cases, summary.n_run, summary.n_skipped) == (12, 12, 0)
    ds = open_store(out)
    assert ds["ssi"].dims == ("controller", "w0", "wr")
    assert ds["ssi"].attrs["units"] == "1" and ds["impact_rate"].attrs["units"] == "1/s"
    assert ds["w0"].attrs["units"] == "rad/s"
    for ctl in ("open-loop", "pi"):
        gain = 0.5 if ctl == "pi" else 1.0
        for w0 in ds.w0.values:
            for wr in ds.wr.values:
                cell = ds.sel(controller=ctl, w0=w0, wr=wr)
                if w0 >= fake.FAIL_W0:
                    assert cell.status == "failed"
                    assert str(cell.message.values).startswith("FloatingPointError: step size")
                    assert math.isnan(float(cell.ssi))
                    assert int(cell.regime) == rg.NO_RESULT
                elif wr == fake.BAD_STATUS_WR:
                    assert cell.status == "failed" and "max_steps" in str(cell.message.values)
                else:
                    assert cell.status == "ok"
                    assert float(cell.ssi) == gain * fake.expected_ssi(w0, 0.5, wr, 0.3)
    # per controller: w0 = 14 at both wr, and wr = 3 at w0 = 6 and 9
    assert summary.n_failed == 2 * (2 + 2)
    assert ds.attrs["drillctl_version"]
    assert json.loads(ds.attrs["study"])["axes"]["w0"] == [6.0, 9.0, 14.0]
    assert ds.attrs["created"].endswith("+00:00")
    assert ds.attrs["n_ok"] + ds.attrs["n_failed"] == 12


def test_rerun_runs_only_missing_cases_and_keeps_finished_records(tmp_path, monkeypatch):
    st = small_study(w0=[6.0, 7.0, 8.0, 9.0], wr=[0.5, 1.0])
    out = tmp_path / "s.zarr"
    run_sweep(st, out, runner=FAKE, workers=2, progress=False)
    cases = journal_path(out) / "cases"
    records = sorted(cases.glob("*.json"))
    assert len(records) == 16
    removed = records[::3]
    kept = {p: p.read_bytes() for p in records if p not in removed}
    for p in removed:
        p.unlink()
    (cases / ".tmp-leftover.json-123").write_text("{half a rec")  # what a kill mid-write leaves
    log = tmp_path / "log"
    log.mkdir()
    monkeypatch.setenv("FAKE_RUNNER_LOG", str(log))
    summary = run_sweep(st, out, runner=FAKE, workers=2, progress=False)
    assert (summary.n_run, summary.n_skipped) == (len(removed), 16 - len(removed))
    assert len(list(log.iterdir())) == len(removed)
    assert all(p.read_bytes() == b for p, b in kept.items())
    assert not list(cases.glob(".tmp-*"))
    ds = open_store(out)
    assert (ds.status == "ok").all()


def test_records_of_older_metric_definitions_run_again_on_resume(tmp_path, monkeypatch, capsys):
    # a journal written before records carried a metrics version (or under another one)
    # must not be mixed into a store with numbers of the current definitions
    from drillctl.metrics import METRICS_VERSION

    st = small_study(w0=[6.0, 9.0], wr=[0.5, 1.0])
    out = tmp_path / "s.zarr"
    run_sweep(st, out, runner=FAKE, workers=1, progress=False)
    records = sorted((journal_path(out) / "cases").glob("*.json"))
    assert all(json.loads(p.read_text())["metrics_version"] == METRICS_VERSION for p in records)
    old = records[:3]
    for p in old[:2]:  # before the stamp
        rec = json.loads(p.read_text())
        del rec["metrics_version"]
        p.write_text(json.dumps(rec))
    rec = json.loads(old[2].read_text())
    rec["metrics_version"] = METRICS_VERSION + 1  # from another drillctl
    old[2].write_text(json.dumps(rec))
    log = tmp_path / "log"
    log.mkdir()
    monkeypatch.setenv("FAKE_RUNNER_LOG", str(log))
    summary = run_sweep(st, out, runner=FAKE, workers=1, progress=False)
    assert (summary.n_stale, summary.n_run, summary.n_skipped) == (3, 3, len(records) - 3)
    assert len(list(log.iterdir())) == 3
    assert all(json.loads(p.read_text())["metrics_version"] == METRICS_VERSION for p in old)
    again = run_sweep(st, out, runner=FAKE, workers=1, progress=False)
    assert (again.n_stale, again.n_run) == (0, 0)


def test_open_store_rebuilds_a_store_that_lags_its_journal(tmp_path):
    st = small_study(w0=[6.0, 7.0], wr=[1.0])
    out = tmp_path / "s.zarr"
    run_sweep(st, out, runner=FAKE, workers=1, progress=False)
    # A kill between the two renames of consolidation leaves no store at all.
    import shutil

    shutil.rmtree(out)
    ds = open_store(out)
    assert (ds.status == "ok").all() and out.exists()


def test_out_that_is_not_this_studys_store_is_refused_and_left_alone(tmp_path):
    st = small_study(w0=[6.0, 7.0], wr=[1.0])
    mine = tmp_path / "mine.zarr"
    mine.mkdir()
    (mine / "notes.txt").write_text("my data")
    with pytest.raises(ConfigError, match="not a sweep store; refusing to overwrite"):
        run_sweep(st, mine, runner=FAKE, workers=1, progress=False)
    assert (mine / "notes.txt").read_text() == "my data" and not journal_path(mine).exists()
    afile = tmp_path / "file.zarr"
    afile.write_text("x")
    with pytest.raises(ConfigError, match="is a file"):
        run_sweep(st, afile, runner=FAKE, workers=1, progress=False)
    assert afile.read_text() == "x"

    out = tmp_path / "s.zarr"
    run_sweep(st, out, runner=FAKE, workers=1, progress=False)
    d = st.to_dict()
    other = Study.from_mapping({**d, "scenario": {**d["scenario"], "speed_amplitude": 2.0}})
    with pytest.raises(ConfigError, match=r"scenario\.speed_amplitude = 0\.5 there, 2\.0 here"):
        run_sweep(other, out, runner=FAKE, workers=1, progress=False)
    renamed = Study.from_mapping({**d, "axes": {"w0": [6.0, 7.0], "wa": [1.0]}, "maps": {}})
    with pytest.raises(ConfigError, match="axes = "):
        run_sweep(renamed, out, runner=FAKE, workers=1, progress=False)
    assert open_store(out).attrs["n_ok"] == 4  # the refused runs left the store as it was
    # An extended axis is the same study: the finished cases are kept, the new ones run.
    wider = small_study(w0=[6.0, 7.0, 8.0], wr=[1.0])
    summary = run_sweep(wider, out, runner=FAKE, workers=1, progress=False)
    assert (summary.n_skipped, summary.n_run) == (4, 2)
    import shutil

    shutil.rmtree(journal_path(out))
    with pytest.raises(ConfigError, match="without its journal"):
        run_sweep(wider, out, runner=FAKE, workers=1, progress=False)
    assert open_store(out).attrs["n_ok"] == 6


def test_bad_scheduler_fails_fast_and_leaves_no_store(tmp_path, monkeypatch):
    import socket

    from drillctl.sweep import engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 0.5)
    with socket.socket() as s:  # a free port: nothing listens there
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    st = small_study(w0=[6.0, 7.0], wr=[1.0])
    out = tmp_path / "s.zarr"
    for address, words in [
        ("nonsense", "expected a Dask scheduler address with a port"),
        (f"tcp://127.0.0.1:{port}", "cannot connect within 0.5 s"),
    ]:
        with pytest.raises(ConfigError, match=words):
            run_sweep(st, out, runner=FAKE, scheduler=address, progress=False)
    assert not out.exists() and not journal_path(out).exists()


def test_bad_gain_on_an_axis_is_refused_before_any_case_runs(tmp_path):
    st = Study.from_mapping(
        {
            "study": {"name": "g", "controllers": ["pi"]},
            "scenario": {"t_end": 10.0},
            "axes": {"w0": [6.0, 7.0], "controller.pi.bandwidth": [-1.0, 2.0]},
        }
    )
    out = tmp_path / "g.zarr"
    with pytest.raises(ConfigError, match=r"axis controller\.pi\.bandwidth = -1\.0: bandwidth"):
        run_sweep(st, out, runner=FAKE, workers=1, progress=False)
    assert not journal_path(out).exists()


def test_a_case_that_kills_its_worker_is_failed_and_the_sweep_goes_on(tmp_path):
    st = small_study(w0=[6.0, 7.0, 8.0, 9.0], wr=[1.0, 2.0])
    out = tmp_path / "s.zarr"
    summary = run_sweep(
        st, out, runner="tests.sweep.fake_runner:crash_run", workers=2, progress=False
    )
    ds = open_store(out)
    crashed = ds.sel(w0=fake.CRASH_W0)
    assert (crashed.status == "failed").all()
    assert all("worker process died" in str(m) for m in crashed.message.values.ravel())
    others = ds.sel(w0=[w for w in ds.w0.values if w != fake.CRASH_W0])
    assert (others.status == "ok").all()
    assert summary.n_failed == 4


def test_time_series_only_when_asked(tmp_path):
    st = small_study(w0=[6.0, 7.0], wr=[1.0])
    run_sweep(st, tmp_path / "a.zarr", runner=FAKE, workers=1, progress=False)
    assert not (tmp_path / "a.zarr.series").exists()
    record = json.loads(
        next((journal_path(tmp_path / "a.zarr") / "cases").glob("*.json")).read_text()
    )
    assert "series" not in record
    kept = Study.from_mapping(
        {**st.to_dict(), "study": {**st.to_dict()["study"], "keep_series": True}}
    )
    run_sweep(kept, tmp_path / "b.zarr", runner=FAKE, workers=1, progress=False)
    files = sorted((tmp_path / "b.zarr.series").glob("*.npz"))
    assert len(files) == 4  # 2 controllers x 2 speeds
    with np.load(files[0]) as z:
        assert z["time"].shape == z["bit_speed"].shape == (11,)
        w0 = z["bit_speed"][0]  # sin(0) = 0: the case's own speed
        np.testing.assert_allclose(z["bit_speed"], w0 + np.sin(z["time"]))


def test_progress_bar_on_request_and_quiet_when_not_a_terminal(tmp_path, capsys):
    st = small_study(w0=[6.0, 7.0], wr=[1.0])
    run_sweep(st, tmp_path / "a.zarr", runner=FAKE, workers=1)  # stderr is not a tty here
    assert capsys.readouterr().err == ""
    run_sweep(st, tmp_path / "b.zarr", runner=FAKE, workers=1, progress=True)
    err = capsys.readouterr().err
    assert "4/4" in err and "case/s" in err  # count, rate (and ETA) from tqdm


# ------------------------------------------------------------------------- regimes
def test_regime_thresholds_and_combinations():
    base = {
        "ssi": 0.0,
        "stick_fraction": 0.0,
        "r_max": 0.1,
        "forward_whirl_fraction": 0.0,
        "backward_whirl_fraction": 0.0,
        "impact_rate": 0.0,
        "contact_fraction": 0.0,
    }
    assert regime_label(rg.classify(base)) == "steady"
    just = 1.0 + 1e-9
    assert rg.classify({**base, "ssi": rg.TORSIONAL_SSI_MIN * just}) == rg.TORSIONAL
    assert rg.classify({**base, "ssi": rg.TORSIONAL_SSI_MIN / just}) == rg.STEADY
    # sticking is stick-slip, not "torsional oscillation" as well
    assert rg.classify({**base, "ssi": 1.0, "stick_fraction": 0.3}) == rg.STICK_SLIP
    # a whirl counts only on a large orbit
    bw = {**base, "backward_whirl_fraction": 0.9}
    assert rg.classify(bw) == rg.STEADY
    code = rg.classify({**bw, "r_max": 1.0, "impact_rate": 3.0, "ssi": 0.5})
    assert regime_label(code) == "torsional oscillation + backward whirl + impacting"
    assert rg.classify({**base, "contact_fraction": 0.5}) == rg.IMPACTING
    # backward rotation is its own flag, beside (not instead of) the stick band
    back = rg.BACKWARD_FRACTION_MIN * just
    assert rg.classify({**base, "backward_rotation_fraction": back}) == rg.BACKWARD_ROTATION
    assert rg.classify({**base, "backward_rotation_fraction": rg.BACKWARD_FRACTION_MIN}) == 0
    code = rg.classify(
        {**base, "ssi": 1.5, "stick_fraction": 0.06, "backward_rotation_fraction": 0.2}
    )
    assert regime_label(code) == "stick-slip + backward rotation"
    assert rg.classify({}) == rg.STEADY  # nothing known sets no flag
    arr = rg.classify_arrays({"ssi": np.array([0.0, 0.5, np.nan])})
    assert arr.tolist() == [rg.STEADY, rg.TORSIONAL, rg.STEADY]


# ----------------------------------------------------------------------------- CLI
def test_cli_quick_sweep_and_errors(tmp_path, capsys):
    out = tmp_path / "q.zarr"
    argv = ["sweep", "--axis", "w0=6:9:4", "--axis", "wr=0.5,1", "--wa", "1", "--controller", "pi"]
    argv += ["--t-end", "20", "--out", str(out), "--runner", FAKE, "--workers", "2", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_cases"] == 8 and summary["n_ok"] == 8
    ds = open_store(out)
    assert ds.w0.values.tolist() == [6.0, 7.0, 8.0, 9.0]
    assert json.loads(ds.attrs["study"])["scenario"]["speed_amplitude"] == 1.0
    assert main(argv) == 0 and json.loads(capsys.readouterr().out)["n_run"] == 0
    assert main(["sweep", "x.toml", "--axis", "w0=1,2"]) == 2
    assert "both given" in capsys.readouterr().err
    assert main(["sweep", "--axis", "w0=1,2"]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["sweep", "--axis", "w0=6,7", "--wa", "-1", "--out", str(tmp_path / "e")]) == 2
    assert "wa" in capsys.readouterr().err


def test_study_file_output_is_relative_to_the_file(tmp_path, capsys):
    d = tmp_path / "studies"
    d.mkdir()
    (d / "s.toml").write_text(
        '[study]\nname = "s"\noutput = "res/s.zarr"\n[scenario]\nt_end = 10.0\n'
        "[axes]\nw0 = [6.0, 8.0]\n"
    )
    os.chdir(tmp_path)
    assert main(["sweep", str(d / "s.toml"), "--runner", FAKE, "--workers", "1"]) == 0
    assert (d / "res" / "s.zarr").exists()
    assert "2 cases" in capsys.readouterr().out


# --------------------------------------------------------------------- size and interrupts
def test_a_grid_over_the_limit_is_refused_before_anything_is_written(tmp_path, capsys):
    """Before: a 10^10-case grid spent minutes and memory expanding cases before the first
    one ran.  Now it is refused at once unless the limit is raised."""
    from drillctl.sweep.study import MAX_CASES

    big = small_study(w0={"start": 1.0, "stop": 10.0, "count": 100_000},
                      wr={"start": 0.1, "stop": 9.0, "count": 100_000})  # fmt: skip
    assert big.n_cells == 2 * 10**10 > MAX_CASES
    out = tmp_path / "big.zarr"
    with pytest.raises(ConfigError, match=r"^the grid has 20,000,000,000 cells \(2 controllers x "):
        run_sweep(big, out, runner=FAKE, progress=False)
    small = small_study()
    with pytest.raises(ConfigError, match=r"expected at most 11"):
        run_sweep(small, out, runner=FAKE, progress=False, max_cases=11)
    assert list(tmp_path.iterdir()) == []
    argv = ["sweep", "--axis", "w0=6:9:4", "--axis", "wr=1:2:4", "--out", str(out), "--runner",
            FAKE, "--workers", "1", "--no-progress"]  # fmt: skip
    line = cli_fails(capsys, [*argv, "--max-cases", "15"], "16 cells", "--max-cases")
    assert "at most 15" in line and not out.exists()
    assert main([*argv, "--max-cases", "16"]) == 0


def test_the_help_names_the_default_limit(capsys):
    from drillctl.sweep.study import MAX_CASES

    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    assert f"{MAX_CASES:,}" in capsys.readouterr().out


def test_ctrl_c_before_the_first_case_says_nothing_was_kept(tmp_path, capsys, monkeypatch):
    """Before: Ctrl-C while a huge grid was expanded said "0 finished case(s) are kept in
    ... and OUT is up to date" although there was no store at all."""
    import drillctl.sweep.engine as engine

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine, "run_sweep", interrupted)
    out = tmp_path / "s.zarr"
    argv = ["sweep", "--axis", "w0=6,7", "--out", str(out), "--runner", FAKE, "--no-progress"]
    assert main(argv) == 130  # cmd_sweep re-raises; main's exit status says "interrupted"
    err = capsys.readouterr().err
    assert "stopped before any case finished" in err and "up to date" not in err


def test_ctrl_c_after_some_cases_counts_what_the_journal_holds(tmp_path, capsys, monkeypatch):
    out = tmp_path / "s.zarr"
    run_sweep(small_study(), out, runner=FAKE, workers=1, progress=False)
    import drillctl.sweep.engine as engine

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine, "run_sweep", interrupted)
    argv = ["sweep", "--axis", "w0=6,9,14", "--axis", "wr=1,3", "--wa", "0.5", "--name", "t",
            "--controller", "open-loop", "--controller", "pi", "--t-end", "10",
            "--out", str(out), "--runner", FAKE]  # fmt: skip
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert f"stopped; {len(list(journal_path(out).glob('cases/*.json')))} finished case(s)" in err
    assert "up to date" not in err


# ---- the new-user QA tests of this module (from tests/test_newuser_qa.py)
def _children(pid: int) -> list[int]:
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(stat.parent.name))
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_sweep_workers_exit_when_the_coordinator_is_killed(tmp_path) -> None:
    """Before: after `kill -9` of `drillctl sweep` its worker processes stayed alive
    forever (blocked on the task queue, ~110 MB each), one set per interrupted run."""
    import os
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "slow_runner.py").write_text(
        "import time\n\ndef run(spec):\n    time.sleep(60)\n    return {'metrics': {}}\n"
    )
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    argv = [sys.executable, "-c", "import sys; from drillctl.cli import main; sys.exit(main())"]
    argv += ["sweep", "--axis", "w0=5,6", "--t-end", "1"]
    argv += ["--runner", "slow_runner:run", "--workers", "2", "--no-progress"]
    argv += ["--out", str(tmp_path / "s.zarr")]
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 30
        while len(workers) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
            workers = _children(proc.pid)
        assert len(workers) >= 2, "the sweep did not start its workers"
        time.sleep(0.5)  # the workers are inside the runner now
        proc.kill()
        proc.wait()
        deadline = time.monotonic() + 10
        alive = workers
        while alive and time.monotonic() < deadline:
            time.sleep(0.2)
            alive = [w for w in workers if Path(f"/proc/{w}").exists() and _running(w)]
        assert not alive, f"workers {alive} outlived their coordinator"
    finally:
        for w in workers:
            try:
                os.kill(w, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _running(pid: int) -> bool:
    """A process that exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sweep_into_a_path_under_a_file_is_a_one_line_error(capsys, tmp_path) -> None:
    """Before: NotADirectoryError traceback from mkdir of the journal."""
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "s.zarr"
    argv = ["sweep", "--axis", "w0=8,9", "--t-end", "1", "--no-progress", "--out", str(out)]
    _fails(capsys, argv, "--out", "afile")


def test_sweep_where_every_case_fails_exits_nonzero(tmp_path, capsys) -> None:
    """Before: `drillctl sweep` exited 0 although no case ran (every case failed)."""
    out = tmp_path / "store.zarr"
    argv = ["sweep", "--axis", "w0=6:7:2", "--t-end", "1", "--out", str(out), "--no-progress",
            "--runner", "tests_failing_runner:run"]  # fmt: skip
    import sys
    import types

    mod = types.ModuleType("tests_failing_runner")

    def run(case):
        raise RuntimeError("this runner always fails")

    mod.run = run  # type: ignore[attr-defined]
    sys.modules["tests_failing_runner"] = mod
    try:
        code = main(argv)
    finally:
        del sys.modules["tests_failing_runner"]
    _, err = capsys.readouterr()
    assert code == 1
    assert "this runner always fails" in err


# ------------------------------------------------- scheduling and the coordinator's reads
def test_guided_batches_cover_every_case_once_and_shrink_to_single_cases():
    from drillctl.sweep.engine import GUIDED_SPLIT, _batches

    cases = [(f"c{i}", {"i": i}) for i in range(307)]
    for workers in (1, 2, 3):
        sizes = []
        flat = []
        for batch in _batches(iter(cases), 16, total=len(cases), workers=workers):
            sizes.append(len(batch))
            flat.extend(batch)
        assert flat == cases  # each case once, in grid order
        assert max(sizes) == 16 and sizes == sorted(sizes, reverse=True)
        # the last batches are single cases: no worker is left with a big one at the end
        assert sizes[-GUIDED_SPLIT * workers :] == [1] * (GUIDED_SPLIT * workers)
    # an explicit size is kept
    assert [len(b) for b in _batches(iter(cases[:10]), 4)] == [4, 4, 2]


def _reads(monkeypatch):
    """Count Journal.read calls (the coordinator's reads of records)."""
    from drillctl.sweep.store import Journal

    calls = []
    real = Journal.read

    def read(self, cid, **kw):
        calls.append(cid)
        return real(self, cid, **kw)

    monkeypatch.setattr(Journal, "read", read)
    return calls


def _rebuilt(out: Path, where: Path):
    """The store of ``out`` rebuilt from a copy of its journal alone, under ``where``."""
    import shutil

    copy = where / out.name
    shutil.copytree(journal_path(out), journal_path(copy))
    return open_store(copy)


def _same(a, b) -> bool:
    a, b = a.copy(), b.copy()
    for ds in (a, b):
        ds.attrs.pop("created")
    return a.identical(b)


def test_the_store_a_sweep_writes_is_its_journal_rebuilt(tmp_path, monkeypatch):
    # The coordinator enters each record into the store's arrays as it writes it, in the
    # order results arrive; the store must be what reading the journal in grid order
    # gives: failures, cells that share a case (open loop across a pi gain axis), units
    # (each case names its own: the last record in grid order wins), after a resume too.
    st = Study.from_mapping(
        {
            "study": {"name": "t", "controllers": ["open-loop", "pi"]},
            "scenario": {"wa": 0.5, "wr": 1.0, "t_end": 10.0},
            "axes": {
                "w0": [6.0, 9.0, 14.0],
                "wr": [1.0, 3.0, 4.0],
                "controller.pi.bandwidth": [1.0, 2.0],
            },
        }
    )
    out = tmp_path / "s.zarr"
    runner = "tests.sweep.fake_runner:unit_run"
    run_sweep(st, out, runner=runner, workers=2, batch_size=1, progress=False)
    ds = open_store(out)
    assert (ds.status == "failed").any() and (ds.status == "ok").any()
    assert ds["ssi"].attrs["units"] == "1 (w0 = 9, wr = 4)"  # the last ok case, pi
    assert _same(ds, _rebuilt(out, tmp_path / "first"))
    records = sorted((journal_path(out) / "cases").glob("*.json"))
    for p in records[::2]:
        p.unlink()
    reads = _reads(monkeypatch)
    summary = run_sweep(st, out, runner=runner, workers=2, progress=False)
    assert summary.n_run == len(records[::2])
    # each record of the earlier run read once to know it is done, once to consolidate;
    # the records written now are not read back
    kept = {p.name[:-5] for p in records[1::2]}
    assert sorted(reads) == sorted([*kept, *kept])
    monkeypatch.undo()
    assert _same(open_store(out), _rebuilt(out, tmp_path / "resumed"))


def test_ctrl_c_in_the_coordinator_leaves_the_store_its_journal_holds(tmp_path, monkeypatch):
    # Ctrl-C lands in the coordinator: here after five records, while the sixth is half
    # entered into the store's arrays (its status set, its metrics not); the store
    # consolidated on the way out must hold exactly what the journal holds.
    from drillctl.sweep.store import ResultArrays

    real_add = ResultArrays.add
    entered = []

    class Interrupting(dict):
        def items(self):
            raise KeyboardInterrupt

    def add(self, rec):
        if len(entered) == 5:  # its status, message and wall time entered, then Ctrl-C
            real_add(self, {**rec, "metrics": Interrupting(rec["metrics"])})
        entered.append(rec["case_id"])
        real_add(self, rec)

    monkeypatch.setattr(ResultArrays, "add", add)
    st = small_study(w0=[6.0, 7.0, 8.0, 9.0], wr=[0.5, 1.0])
    out = tmp_path / "s.zarr"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(st, out, runner=FAKE, workers=1, batch_size=1, progress=False)
    monkeypatch.undo()
    ds = open_store(out)
    assert int((ds.status == "ok").sum()) == len(list((journal_path(out) / "cases").glob("*.json")))
    assert int((ds.status == "ok").sum()) >= 6  # the half-entered record is whole in the store
    assert _same(ds, _rebuilt(out, tmp_path / "rebuilt"))
    # and the sweep resumes from there
    assert run_sweep(st, out, runner=FAKE, workers=1, progress=False).n_skipped >= 6
