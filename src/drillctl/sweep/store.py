"""The labelled result store of a sweep, and the journal that makes it crash-safe.

On disk, for ``--out OUT`` (e.g. ``map.zarr``)::

    OUT/                       xarray Dataset in Zarr (format 2), rebuilt from the journal
    OUT.journal/
        study.json             the study, as JSON (rewritten atomically at each start)
        cases/<case_id>.json   one record per finished case, ok or failed
    OUT.series/<case_id>.npz   time series, only when the study asks for them

**The journal is the truth; the Zarr store is a view of it.**  Each record is written
to a temporary file in ``cases/``, then renamed to ``<case_id>.json``.  ``rename``
within one directory is atomic on POSIX, so at every instant a record either exists
whole or not at all: a SIGKILL mid-write leaves only a ``.tmp-*`` file, which is
ignored and cleaned up.  Records are not fsync'ed (a process kill does not need it,
and it cost more than the journal itself); after a power loss a record the kernel had
not written yet may be empty or torn.  A record counts as done only if it reads whole
(UTF-8 JSON, its own case id, status ok or failed): an empty, torn, or otherwise
damaged record counts as missing, and its case runs again.  Records are written by the one
coordinating process as results arrive, so a case is lost by a kill only while it
is still running.  On rerun, the cases whose record exists are skipped and the
others run; then the Dataset is consolidated from all records (the engine enters each
record into a :class:`ResultArrays` as it writes it, and reads back from the journal
only the records of earlier runs: the arrays are the same as reading every record).

Consolidation writes the whole Dataset to ``OUT.tmp-<pid>`` and swaps it in by two
renames (old aside, new in place, old removed).  A kill between the two leaves no
``OUT``; :func:`open_store` then rebuilds it from the journal, so nothing finished is
lost at any moment.  Every chunk is written, even one of fill values only (attribute
``all_chunks_written``), so that a store missing a chunk or its metadata is known to be
damaged: :func:`open_store` rebuilds it from the journal too, and refuses it (naming
what is missing) when there is no journal.

Dataset layout: dimensions ``controller`` and one per axis (coordinates with
``units``); one float variable per metric (``units``, ``long_name``); ``status``
(``ok`` / ``failed`` / ``missing``), ``message``, ``case_id``, ``wall_time`` (s),
``regime`` (int16 bit flags, CF ``flag_masks``/``flag_meanings``) and
``regime_label``; attributes ``drillctl_version``, ``study`` (JSON), ``created``
(UTC, ISO 8601), the versions of the libraries, and the case counts.
"""

from __future__ import annotations

import datetime as _dt
import functools
import itertools
import json
import os
import shutil
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError, DataError
from ..files import read_text
from ..metrics import ENSEMBLE_METRICS, METRICS, METRICS_VERSION, WINDOW_METRICS
from .cases import iter_cells
from .regimes import NO_RESULT, REGIME_FLAGS, REGIME_METRICS, classify_arrays, regime_label
from .study import Study

if TYPE_CHECKING:  # pragma: no cover
    import xarray as xr

__all__ = [
    "METRIC_INFO",
    "Journal",
    "ResultArrays",
    "build_dataset",
    "check_target",
    "consolidate",
    "journal_path",
    "open_store",
    "series_path",
]

METRIC_INFO: dict[str, tuple[str, str]] = {
    **{name: (METRICS[name].unit, METRICS[name].meaning) for name in WINDOW_METRICS},
    **{name: (m.unit, m.meaning) for name, m in ENSEMBLE_METRICS.items()},
}
"""Units and long names of the metrics the shipped runner reports (window quantities, and
the ensemble statistics of a study with an ``[ensemble]`` table), from
:data:`drillctl.metrics.METRICS` and :data:`drillctl.metrics.ENSEMBLE_METRICS`."""

STATUS_OK = "ok"
STATUS_FAILED = "failed"
STATUS_MISSING = "missing"


def _named(out: str | Path) -> Path:
    """``out`` as a Path, refused when it has no name to put a suffix on (``/``, ``.``):
    the journal and the series live beside the store, under its name."""
    p = Path(out)
    if not p.name or p.name == "..":
        raise ConfigError(
            f"store = {str(out)!r}: expected a store path ending in a name, e.g. map.zarr"
        )
    return p


def journal_path(out: str | Path) -> Path:
    """The journal directory of store ``out``: ``out + ".journal"``."""
    out = _named(out)
    return out.with_name(out.name + ".journal")


def series_path(out: str | Path) -> Path:
    """The time-series directory of store ``out``: ``out + ".series"``."""
    out = _named(out)
    return out.with_name(out.name + ".series")


def _atomic_write(path: str | os.PathLike[str], text: str, *, durable: bool = False) -> None:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place.

    The rename makes the write atomic for every reader and against the death of this
    process (the kernel holds the data).  ``durable`` adds an fsync, which only a
    power loss needs; case records skip it (a record torn by a power loss fails to
    parse and its case simply runs again), the study file takes it.
    """
    head, name = os.path.split(os.fspath(path))
    tmp = os.path.join(head, f".tmp-{name}-{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
        if durable:
            fh.flush()
            os.fsync(fh.fileno())
    os.replace(tmp, path)


class Journal:
    """One JSON file per finished case under ``root/cases``; see the module docstring."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.cases = self.root / "cases"

    def create(self) -> Journal:
        self.cases.mkdir(parents=True, exist_ok=True)
        for stale in self.cases.glob(".tmp-*"):
            stale.unlink(missing_ok=True)
        return self

    def exists(self) -> bool:
        return self.cases.is_dir()

    def write_study(self, study: Study) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        _atomic_write(self.root / "study.json", json.dumps(study.to_dict(), indent=2), durable=True)

    def read_study(self) -> Study:
        path = self.root / "study.json"
        if not path.exists():
            raise DataError(f"no study.json in journal {str(self.root)!r}: not a sweep journal")
        text = read_text(path, "journal file", error=DataError)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise DataError(
                f"journal file {str(path)!r} is not valid JSON ({exc.msg} at line {exc.lineno}); "
                "it is damaged"
            ) from None
        if not isinstance(data, dict):
            raise DataError(f"journal file {str(path)!r} holds no study table; it is damaged")
        return Study.from_mapping(data)

    def record(self, record: Mapping[str, Any]) -> None:
        """Write one finished case atomically (tmp file, fsync, rename), stamped with
        :data:`drillctl.metrics.METRICS_VERSION`."""
        cid = record["case_id"]
        rec = {**record, "metrics_version": METRICS_VERSION}
        _atomic_write(os.path.join(self.cases, f"{cid}.json"), json.dumps(rec, allow_nan=True))

    def done_ids(self) -> set[str]:
        """Ids of every case with a whole record (ok or failed; see :meth:`read`)."""
        if not self.cases.is_dir():
            return set()
        names = [p.name[:-5] for p in os.scandir(self.cases) if p.name.endswith(".json")]
        return {cid for cid in names if not cid.startswith(".") and self.read(cid) is not None}

    def scan(self) -> tuple[set[str], set[str]]:
        """``(done_ids(), stale_ids())`` from one read of each record."""
        done: set[str] = set()
        stale: set[str] = set()
        if not self.cases.is_dir():
            return done, stale
        for p in os.scandir(self.cases):
            cid = p.name[:-5]
            if not p.name.endswith(".json") or cid.startswith("."):
                continue
            rec = self.read(cid, any_version=True)
            if rec is not None:
                current = rec.get("metrics_version", 1) == METRICS_VERSION
                (done if current else stale).add(cid)
        return done, stale

    def stale_ids(self) -> set[str]:
        """Ids of whole records written under another metrics version (or before records
        carried one): they count as not done, so a resumed sweep runs them again."""
        if not self.cases.is_dir():
            return set()
        names = [p.name[:-5] for p in os.scandir(self.cases) if p.name.endswith(".json")]
        return {
            cid
            for cid in names
            if not cid.startswith(".") and self.read(cid, any_version=True) is not None
            and self.read(cid) is None
        }  # fmt: skip

    def read(self, cid: str, *, any_version: bool = False) -> dict[str, Any] | None:
        """The record of case ``cid``, or None when there is none, it is damaged or (unless
        ``any_version``) it was written under another metrics version.

        A record is whole when it is UTF-8 JSON, names its own case id and has status
        ok or failed.  Anything else — empty, torn, other bytes — cannot come from a kill
        (records appear by rename) but can from a power loss or a disk fault; the case
        then counts as not done, and runs again (its new record replaces the bad one).
        """
        path = self.cases / f"{cid}.json"
        try:
            text = read_text(path, "journal record", error=DataError)
            rec = json.loads(text)
        except (DataError, json.JSONDecodeError):
            return None
        ok = (
            isinstance(rec, dict)
            and rec.get("case_id") == cid
            and rec.get("status") in (STATUS_OK, STATUS_FAILED)
            and (any_version or rec.get("metrics_version", 1) == METRICS_VERSION)
        )
        return rec if ok else None

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for cid in sorted(self.done_ids()):
            rec = self.read(cid)
            if rec is not None:
                yield rec

    def __len__(self) -> int:
        return len(self.done_ids())


def _is_sweep_store(out: Path) -> bool:
    """Whether ``out`` is a Zarr store written by :func:`consolidate` (its root attributes
    name the study and the journal)."""
    try:
        attrs = json.loads((out / ".zattrs").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(attrs, dict) and "study" in attrs and "journal" in attrs


def _identity(study: Study) -> dict[str, Any]:
    """What makes two studies the same sweep, flattened to ``{"table.key": value}``.

    Axis values and the list of controllers may change between runs into one store
    (an extended axis or an added controller keeps every finished case, see
    :mod:`.cases`); the description, the output path and the map pairs do not affect
    results.  Everything else — the name, the axis names, the scenario, the plant,
    drive and simulator overrides, ``keep_series`` — must match.
    """
    d = study.to_dict()
    flat: dict[str, Any] = {
        "study.name": study.name,
        "study.keep_series": study.keep_series,
        "axes": sorted(a.name for a in study.axes),
    }
    for table in ("scenario", "plant", "drive", "simulation", "measurement"):
        for key, value in d.get(table, {}).items():
            flat[f"{table}.{key}"] = value
    return flat


def check_target(out: str | Path, study: Study) -> None:
    """Refuse to run ``study`` into ``out`` unless ``out`` is new or holds this study.

    Raises :class:`~drillctl.errors.ConfigError` when ``out`` exists but is not a
    sweep store (it would be overwritten), when it is a store without its journal
    (resuming would replace its results with an empty grid), or when its journal
    belongs to a different study (results of two studies are never mixed in one
    store).  Controller tuning tables are compared for the controllers both studies
    share.
    """
    out = Path(out)
    journal = Journal(journal_path(out))
    fix = f"choose another --out, or delete {str(out)!r} and {str(journal.root)!r} to start over"
    if out.exists() and not _is_sweep_store(out):
        what = "a file" if not out.is_dir() else "a directory that is not a sweep store"
        raise ConfigError(f"--out {str(out)!r} exists and is {what}; refusing to overwrite it")
    if not (journal.root / "study.json").exists():
        if out.exists():
            raise ConfigError(
                f"--out {str(out)!r} is a sweep store without its journal "
                f"{str(journal.root)!r}, so it cannot be resumed; {fix}"
            )
        return
    try:
        prior = journal.read_study()
    except (ConfigError, DataError, ValueError) as exc:
        raise ConfigError(
            f"journal {str(journal.root)!r} holds an unreadable study ({exc}); {fix}"
        ) from None
    old, new = _identity(prior), _identity(study)
    for c in set(prior.controllers) & set(study.controllers):
        for key in sorted(
            set(prior.controller_tables.get(c, {})) | set(study.controller_tables.get(c, {}))
        ):
            old[f"controller.{c}.{key}"] = prior.controller_tables.get(c, {}).get(key, "(default)")
            new[f"controller.{c}.{key}"] = study.controller_tables.get(c, {}).get(key, "(default)")
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key, "(default)"), new.get(key, "(default)")
        if a != b:
            raise ConfigError(
                f"--out {str(out)!r} holds a different study ({key} = {a!r} there, {b!r} "
                f"here); results of two studies are never mixed in one store: {fix}"
            )


@functools.cache
def _versions() -> dict[str, str]:
    """The versions of Python and of the libraries a store is written with (looked up once
    a process: importlib.metadata scans the installed distributions)."""
    from importlib import metadata

    out = {"python": sys.version.split()[0]}
    for pkg in ("drillctl", "numpy", "scipy", "numba", "xarray", "zarr", "dask", "distributed"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


def _coord_values(values: tuple[Any, ...]) -> np.ndarray:
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float)
    return np.asarray([str(v) for v in values], dtype=object)


class ResultArrays:
    """The per-cell arrays of a study's Dataset, filled one record at a time.

    :func:`build_dataset` fills them from the journal.  The engine places the cells while
    it plans the sweep and :meth:`add` s each record as it writes it to the journal, so
    that consolidation reads only the records of earlier runs; the arrays are then what
    reading every record in grid order gives (a metric's unit from the last record in grid
    order that names it).  Cells that share a case (a gain axis that another controller
    ignores) take their case's first cell's values in :meth:`finish`.
    """

    def __init__(self, study: Study) -> None:
        shape = study.shape
        self.shape = shape
        self.ids = np.full(shape, "", dtype=object)
        self.status = np.full(shape, STATUS_MISSING, dtype=object)
        self.message = np.full(shape, "", dtype=object)
        self.wall = np.full(shape, np.nan)
        self.metrics: dict[str, np.ndarray] = {}
        self.units: dict[str, str] = {}
        self.first: dict[str, int] = {}  # case id -> flat index of its first cell
        self._copies: list[tuple[int, int]] = []  # (flat index, flat index of its first cell)
        self._added = np.zeros(study.n_cells, dtype=bool)  # by flat index
        # flat views (the arrays are C-contiguous, so these share their memory)
        self._status, self._message, self._wall = (
            a.reshape(-1) for a in (self.status, self.message, self.wall)
        )
        self._flat: dict[str, np.ndarray] = {}  # of the metric arrays
        # each distinct units table, with the flat index of the last record that had it
        self._unit_tables: dict[Any, tuple[int, Mapping[str, Any]]] = {}
        self._n = 0

    def place(self, index: tuple[int, ...], cid: str) -> bool:
        """Put case ``cid`` at the next cell, ``index`` (cells come in grid order, C
        order); True the first time the case is met."""
        self.ids[index] = cid
        flat = self._n
        self._n += 1
        src = self.first.setdefault(cid, flat)
        if src != flat:
            self._copies.append((flat, src))
            return False
        return True

    def add(self, rec: Mapping[str, Any]) -> None:
        """Enter one whole record (of a placed case; others are ignored)."""
        cid = rec["case_id"]
        flat = self.first.get(cid)
        if flat is None:
            return
        self._status[flat] = rec.get("status", STATUS_FAILED)
        self._message[flat] = rec.get("message", "")
        self._wall[flat] = rec.get("wall_time", np.nan)
        for name, value in (rec.get("metrics") or {}).items():
            arr = self._flat.get(name)
            if arr is None:
                self.metrics[name] = np.full(self.shape, np.nan)
                arr = self._flat[name] = self.metrics[name].reshape(-1)
            arr[flat] = np.nan if value is None else float(value)
        units = rec.get("units") or {}
        if units:
            try:
                key: Any = tuple(units.items())
                hash(key)
            except TypeError:  # a unit that is not text: compare by its JSON form
                key = json.dumps(units, sort_keys=True, default=str)
            seen = self._unit_tables.get(key)
            if seen is None or seen[0] < flat:
                self._unit_tables[key] = (flat, units)
        # last: a record entered only in part (Ctrl-C midway) is read again by fill()
        self._added[flat] = True

    def fill(self, journal: Journal) -> None:
        """:meth:`add` the journal's record of every placed case not added yet."""
        for cid, flat in self.first.items():  # in grid order (placed so)
            if not self._added[flat]:
                rec = journal.read(cid)
                if rec is not None:
                    self.add(rec)

    def finish(self) -> None:
        """Copy each case's values to the other cells that share it; collect the units
        (each from the last record in grid order that names it)."""
        arrays = [self._status, self._message, self._wall, *self._flat.values()]
        for flat, src in self._copies:
            for arr in arrays:
                arr[flat] = arr[src]
        self._copies = []
        for _, units in sorted(self._unit_tables.values(), key=lambda t: t[0]):
            self.units.update(units)


def build_dataset(study: Study, journal: Journal, arrays: ResultArrays | None = None) -> xr.Dataset:
    """The labelled Dataset of ``study`` from the records in ``journal`` (missing cases
    marked); ``arrays``, when given, already holds the cells and some records."""
    import xarray as xr

    from .. import __version__

    if arrays is None:
        arrays = ResultArrays(study)
        for cell in iter_cells(study):
            arrays.place(cell.index, cell.case_id)
    arrays.fill(journal)
    arrays.finish()
    shape = study.shape
    dims = ("controller", *(a.name for a in study.axes))
    status, message, ids, wall = arrays.status, arrays.message, arrays.ids, arrays.wall
    metrics, units = arrays.metrics, arrays.units
    coords: dict[str, Any] = {
        "controller": ("controller", np.asarray(study.controllers, dtype=object))
    }
    for a in study.axes:
        coords[a.name] = (a.name, _coord_values(a.values), {"units": a.unit, "long_name": a.label})
    data: dict[str, Any] = {}
    for name in sorted(metrics):
        unit, long_name = METRIC_INFO.get(name, (units.get(name, ""), name))
        data[name] = (dims, metrics[name], {"units": units.get(name, unit), "long_name": long_name})
    ok = status == STATUS_OK
    codes = classify_arrays(metrics) if metrics else np.zeros(shape, dtype=np.int16)
    codes = np.where(ok, codes, NO_RESULT).astype(np.int16)
    labels = (
        np.vectorize(regime_label, otypes=[object])(codes) if codes.size else codes.astype(object)
    )
    data["regime"] = (
        dims,
        codes,
        {
            "long_name": "regime (bit flags; -1 = no result)",
            "flag_masks": list(REGIME_FLAGS),
            "flag_meanings": " ".join(t.replace(" ", "_") for t in REGIME_FLAGS.values()),
            "units": "1",
        },
    )
    data["regime_label"] = (dims, labels, {"long_name": "regime"})
    medians = {k: metrics[f"{k}_median"] for k in REGIME_METRICS if f"{k}_median" in metrics}
    if medians:
        # an ensemble's regime: each flag from its metric's median over the members, i.e.
        # set where most members show it (a chaotic cell's member 0 is one sample)
        ens = np.where(ok, classify_arrays(medians), NO_RESULT).astype(np.int16)
        data["regime_ensemble"] = (
            dims,
            ens,
            {
                "long_name": "regime of the ensemble (each flag from its metric's median over "
                "the members: shown by most of them; -1 = no result)",
                "flag_masks": list(REGIME_FLAGS),
                "flag_meanings": " ".join(t.replace(" ", "_") for t in REGIME_FLAGS.values()),
                "units": "1",
            },
        )
    data["status"] = (dims, status, {"long_name": "case status: ok, failed or missing"})
    data["message"] = (dims, message, {"long_name": "why a case failed"})
    data["case_id"] = (dims, ids, {"long_name": "deterministic case id (hash of its full config)"})
    data["wall_time"] = (
        dims,
        wall,
        {"units": "s", "long_name": "wall time of the case on its worker"},
    )
    n_ok = int(ok.sum())
    n_failed = int((status == STATUS_FAILED).sum())
    attrs = {
        "title": study.name,
        "description": study.description,
        "drillctl_version": __version__,
        "study": json.dumps(study.to_dict()),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "versions": json.dumps(_versions()),
        "n_cells": int(np.prod(shape)),
        "n_ok": n_ok,
        "n_failed": n_failed,
        "n_missing": int(np.prod(shape)) - n_ok - n_failed,
        "journal": journal.root.name,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


_ZARR_OPTIONS: dict[str, Any] = {
    "mode": "w",
    "zarr_format": 2,
    "consolidated": True,
    "write_empty_chunks": True,
}


def _to_zarr(ds: xr.Dataset, path: Path) -> None:
    """``ds.to_zarr(path)`` into a new directory, the same files byte for byte, in a
    third of the time: the store is encoded into memory and its ~90 small files are then
    written in one go (zarr's ``LocalStore`` writes each through a thread hop and a
    temporary file of its own, which cost twice the encoding; the whole directory is
    swapped in by rename anyway)."""
    import zarr

    if int(zarr.__version__.split(".")[0]) < 3:  # pragma: no cover - zarr 2's stores differ
        ds.to_zarr(path, **_ZARR_OPTIONS)
        return
    files: dict[str, Any] = {}
    ds.to_zarr(zarr.storage.MemoryStore(files), **_ZARR_OPTIONS)
    path.mkdir(parents=True)
    made = {path}
    for key, buf in files.items():
        target = path.joinpath(*key.split("/"))
        if target.parent not in made:
            target.parent.mkdir(parents=True, exist_ok=True)
            made.add(target.parent)
        with open(target, "wb") as fh:
            fh.write(buf.as_buffer_like())


def consolidate(
    study: Study,
    out: str | Path,
    journal: Journal | None = None,
    arrays: ResultArrays | None = None,
) -> xr.Dataset:
    """Build the Dataset from the journal and swap it in at ``out`` (see module docstring);
    ``arrays`` as in :func:`build_dataset`."""
    out = Path(out)
    # not `journal or ...`: an empty Journal is falsy, and len() reads every record
    journal = journal if journal is not None else Journal(journal_path(out))
    ds = build_dataset(study, journal, arrays)
    out.parent.mkdir(parents=True, exist_ok=True)
    for stale in list(out.parent.glob(out.name + ".tmp-*")) + list(
        out.parent.glob(out.name + ".old-*")
    ):
        shutil.rmtree(stale, ignore_errors=True)
    tmp = out.with_name(f"{out.name}.tmp-{os.getpid()}")
    # every chunk, even one of NaN only, so that a missing chunk means damage (_damage)
    ds.attrs["all_chunks_written"] = 1
    _to_zarr(ds, tmp)
    old = out.with_name(f"{out.name}.old-{os.getpid()}")
    if out.exists():
        os.replace(out, old)
    os.replace(tmp, out)
    shutil.rmtree(old, ignore_errors=True)
    return ds


def _read(out: Path) -> xr.Dataset:
    """Load a store, with text variables as ``object`` arrays (numpy's StringDType, which
    zarr returns, cannot take NaN in ``Dataset.where``)."""
    import xarray as xr

    ds = xr.open_zarr(out, zarr_format=2, consolidated=True, chunks=None).load()
    for name in list(ds.variables):
        if ds[name].dtype.kind == "T":
            ds[name] = ds[name].astype(object)
    return ds


def _damage(out: Path) -> str | None:
    """What is missing from the store ``out`` (its metadata, a chunk), or None.

    Chunks are checked only in stores that write every chunk (``all_chunks_written``);
    in older ones an absent chunk may be one of fill values.
    """
    meta_path = out / ".zmetadata"
    if not meta_path.is_file():
        return "its metadata .zmetadata is missing"
    try:
        meta = json.loads(read_text(meta_path, "store metadata", error=DataError))["metadata"]
        if not meta.get(".zattrs", {}).get("all_chunks_written"):
            return None
        for key, info in meta.items():
            if not key.endswith("/.zarray"):
                continue
            name = key[: -len("/.zarray")]
            sep = info.get("dimension_separator") or "."
            grid = [range(-(-n // c)) for n, c in zip(info["shape"], info["chunks"], strict=True)]
            for index in itertools.product(*grid) if grid else [(0,)]:
                chunk = sep.join(str(i) for i in index)
                if not (out / name / chunk).is_file():
                    return f"chunk {name}/{chunk} is missing"
    except (DataError, ValueError, KeyError, TypeError, AttributeError) as exc:
        return f"its metadata .zmetadata is unreadable ({exc})"
    return None


def open_store(out: str | Path) -> xr.Dataset:
    """Open a sweep store as an in-memory Dataset.

    If the journal holds records the store does not (a sweep that was killed), or the
    store is missing, damaged (:func:`_damage`: metadata or a chunk missing) or
    unreadable, the store is first rebuilt from the journal.  Without a journal a store
    that is not whole is a :class:`~drillctl.errors.DataError` saying what is missing.
    """

    out = Path(out)
    journal = Journal(journal_path(out))
    if journal.exists():
        if out.exists() and _damage(out) is None:
            try:
                ds = _read(out)
            except Exception:  # unreadable (zarr raises many types): rebuilt below
                ds = None
            if ds is not None:
                missing = set(ds["case_id"].values[ds["status"].values == STATUS_MISSING].tolist())
                if not missing & journal.done_ids():
                    return ds
        return consolidate(journal.read_study(), out, journal)
    if not out.exists():
        raise DataError(f"no sweep store at {str(out)!r} (and no journal {str(journal.root)!r})")
    reason = _damage(out) if out.is_dir() else "it is a file"
    if reason is not None:
        raise DataError(
            f"{str(out)!r} is not a whole sweep store ({reason}) and has no journal "
            f"{str(journal.root)!r} to rebuild it from"
        )
    try:
        return _read(out)
    except Exception as exc:  # zarr raises several unrelated types for a non-store
        raise DataError(f"{str(out)!r} is not a readable sweep store: {exc}") from None
