"""The journal and the store (:mod:`drillctl.sweep.store`): damage to either is either
repaired from the other or reported in one line, never read as a result.

Rows of issue 13: a journal record with non-UTF-8 bytes raised ``UnicodeDecodeError``;
an empty or truncated record counted as done ("8 already done, 0 run now") and its case
stayed missing for good; a truncated ``study.json`` or a store without ``.zmetadata``
raised ``JSONDecodeError`` / ``ValueError`` from ``drillctl report``; a store whose SSI
chunks were deleted reported "–" medians with exit 0 instead of rebuilding from the
intact journal.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from drillctl.cli import main
from drillctl.errors import DataError
from drillctl.sweep import Journal, Study, journal_path, open_store, run_sweep
from tests._cli import cli_fails

FAKE = "tests.sweep.fake_runner:fake_run"


def _study() -> Study:
    return Study.from_mapping(
        {
            "study": {"name": "t", "controllers": ["open-loop"]},
            "scenario": {"t_end": 10.0},
            "axes": {"w0": [6.0, 7.0, 8.0, 9.0], "wr": [1.0, 2.0]},
        }
    )


@pytest.fixture
def swept(tmp_path):
    """A finished 8-case sweep (stand-in runner): its store, journal and intact dataset."""
    out = tmp_path / "s.zarr"
    run_sweep(_study(), out, runner=FAKE, workers=1, progress=False)
    return out, Journal(journal_path(out)), open_store(out)


@pytest.mark.parametrize(
    "damage",
    [b"", b'{"case_id": "', b"\xff\xfe{}", b"[1, 2]", b'{"status": "ok", "metrics": {}}'],
    ids=["empty", "truncated", "not-utf8", "not-a-record", "no-case-id"],
)
def test_a_damaged_record_is_not_done_and_its_case_runs_again(swept, damage) -> None:
    out, journal, intact = swept
    cid = sorted(journal.done_ids())[3]
    (journal.cases / f"{cid}.json").write_bytes(damage)
    assert cid not in journal.done_ids() and journal.read(cid) is None
    summary = run_sweep(_study(), out, runner=FAKE, workers=1, progress=False)
    assert (summary.n_skipped, summary.n_run, summary.n_ok) == (7, 1, 1)
    assert journal.read(cid) is not None and len(journal) == 8
    np.testing.assert_array_equal(open_store(out)["ssi"].values, intact["ssi"].values)


def test_a_damaged_record_in_the_cli_counts_as_missing(swept, capsys) -> None:
    out, journal, _ = swept
    (journal.cases / f"{sorted(journal.done_ids())[0]}.json").write_bytes(b"")
    argv = ["sweep", "--axis", "w0=6,7,8,9", "--axis", "wr=1,2", "--t-end", "10", "--name", "t",
            "--out", str(out), "--runner", FAKE, "--workers", "1", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    assert "7 already done, 1 run now (1 ok, 0 failed)" in capsys.readouterr().out


@pytest.mark.parametrize("what", ["metadata", "chunk"])
def test_a_damaged_store_is_rebuilt_from_its_journal(swept, what) -> None:
    out, _, intact = swept
    if what == "metadata":
        (out / ".zmetadata").unlink()
    else:
        for chunk in (out / "ssi").glob("[0-9]*"):
            chunk.unlink()
    ds = open_store(out)
    np.testing.assert_array_equal(ds["ssi"].values, intact["ssi"].values)
    assert (out / ".zmetadata").exists() and list((out / "ssi").glob("[0-9]*"))


def test_the_report_of_a_store_missing_its_ssi_chunks_has_the_medians(swept, capsys) -> None:
    out, _, intact = swept
    for chunk in (out / "ssi").glob("[0-9]*"):
        chunk.unlink()
    html = out.parent / "r.html"
    assert main(["report", str(out), "-o", str(html)]) == 0
    capsys.readouterr()
    median = float(np.nanmedian(intact["ssi"].values))
    assert f"{median:.3g}" in html.read_text()


def test_a_damaged_store_without_a_journal_is_refused_naming_what_is_missing(swept, capsys) -> None:
    out, journal, _ = swept
    shutil.rmtree(journal.root)
    for chunk in (out / "ssi").glob("[0-9]*"):
        chunk.unlink()
    with pytest.raises(
        DataError, match=r"not a whole sweep store \(chunk ssi/0\.0\.0 is missing\)"
    ):
        open_store(out)
    (out / ".zmetadata").unlink()
    cli_fails(capsys, ["report", str(out), "-o", str(out.parent / "r.html")],
              ".zmetadata is missing", "no journal")  # fmt: skip


@pytest.mark.parametrize("damage", [b'{"study": {"na', b"\xff\xfe", b"[]"])
def test_a_damaged_study_file_is_one_line(swept, capsys, damage) -> None:
    out, journal, _ = swept
    (journal.root / "study.json").write_bytes(damage)
    shutil.rmtree(out)  # the store must be rebuilt, from a journal whose study is damaged
    with pytest.raises(DataError, match=r"journal file .*study\.json"):
        journal.read_study()
    cli_fails(capsys, ["report", str(out), "-o", str(out.parent / "r.html")], "study.json")
    # resuming says what to do
    argv = ["sweep", "--axis", "w0=6,7,8,9", "--axis", "wr=1,2", "--t-end", "10", "--name", "t",
            "--out", str(out), "--runner", FAKE, "--no-progress"]  # fmt: skip
    cli_fails(capsys, argv, "unreadable study", "start over")


@pytest.mark.parametrize("out", ["/", ".", "..", "a/.."])
def test_a_store_path_needs_a_name(out) -> None:
    """Found by tests/cli/test_fuzz.py: ``drillctl sweep --out /`` (and ``report /``) raised
    ValueError naming the journal beside a store without a name."""
    from drillctl.errors import ConfigError
    from drillctl.sweep.store import series_path

    for where in (journal_path, series_path):
        with pytest.raises(ConfigError, match=r"expected a store path ending in a name"):
            where(out)


def test_scan_is_done_and_stale_ids_in_one_pass(swept) -> None:
    import json

    from drillctl.metrics import METRICS_VERSION

    _, journal, _ = swept
    paths = sorted(journal.cases.glob("*.json"))
    rec = json.loads(paths[0].read_text())
    rec["metrics_version"] = METRICS_VERSION + 1
    paths[0].write_text(json.dumps(rec))
    rec = json.loads(paths[1].read_text())
    del rec["metrics_version"]
    paths[1].write_text(json.dumps(rec))
    paths[2].write_bytes(b'{"case_id": "')  # torn: neither done nor stale
    (journal.cases / ".tmp-x.json").write_text("{}")
    done, stale = journal.scan()
    assert (done, stale) == (journal.done_ids(), journal.stale_ids())
    assert len(done) == len(paths) - 3 and len(stale) == 2


def test_consolidation_reads_each_record_once(swept, monkeypatch) -> None:
    # an empty-looking Journal must not be replaced through `journal or ...`, whose
    # len() reads every record before the Dataset reads them again
    from drillctl.sweep.store import consolidate

    out, journal, ds = swept
    reads = []
    real = Journal.read
    monkeypatch.setattr(
        Journal, "read", lambda self, cid, **kw: reads.append(cid) or real(self, cid, **kw)
    )
    for j in (journal, None):
        reads.clear()
        again = consolidate(_study(), out, j)
        assert sorted(reads) == sorted(p.name[:-5] for p in journal.cases.glob("*.json"))
        np.testing.assert_array_equal(again["ssi"].values, ds["ssi"].values)


def test_the_store_is_written_as_zarr_writes_it_byte_for_byte(swept, tmp_path) -> None:
    # consolidation encodes the store in memory and writes its files itself; they must be
    # the files xarray/zarr write to a directory, every name and every byte
    from drillctl.sweep.store import _ZARR_OPTIONS, _to_zarr, build_dataset

    _, journal, stored = swept
    ds = build_dataset(_study(), journal)  # what consolidation writes
    ds.attrs["all_chunks_written"] = 1
    ds.to_zarr(tmp_path / "a.zarr", **_ZARR_OPTIONS)
    _to_zarr(ds, tmp_path / "b.zarr")

    def files(root):
        return {
            p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()
        }

    a, b = files(tmp_path / "a.zarr"), files(tmp_path / "b.zarr")
    assert len(a) > 20 and sorted(a) == sorted(b)
    assert all(a[k] == b[k] for k in a)
    again = open_store(tmp_path / "b.zarr")
    again.attrs["created"] = stored.attrs["created"]
    assert again.identical(stored)
