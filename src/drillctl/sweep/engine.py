"""Running the cases of a study: a local process pool, or a Dask cluster.

One coordinating process expands the study into cases (lazily), skips those the
journal already holds, hands the others to workers in batches, and writes each
result to the journal as it comes back (see :mod:`drillctl.sweep.store`).  At most a
few batches per worker are in flight, and a record is dropped once written and
entered into the store's arrays (:class:`~drillctl.sweep.store.ResultArrays`: a
few numbers a cell), so memory stays flat however large the grid and consolidation
reads back only the records of earlier runs.  The batches are guided (up to 16
cases, shrinking to single cases as the sweep nears its end, :func:`_batches`), so
that the workers finish together.

Backends
--------
``local`` (default)
    :class:`concurrent.futures.ProcessPoolExecutor`, ``fork`` start method on Linux
    (workers inherit the imported, compiled simulator instead of paying the import
    again).  If a worker process dies (a segfault, the OOM killer), the pool is
    rebuilt and the cases it held are run again one at a time; a case
    that kills its worker :data:`MAX_ATTEMPTS` times when run alone is recorded as failed.
``dask`` (``scheduler="tcp://host:port"``)
    :mod:`distributed`; the scheduler reschedules the tasks of a lost worker on the
    others, and a task that killed :data:`MAX_ATTEMPTS` workers (``KilledWorker``)
    is recorded as failed.  Workers need drillctl installed (and the runner's
    module importable).

Both run the same function on the same specs, so their results are identical.

The case runner is a module-level function ``runner(spec) -> result`` named by
``"module:function"`` (default :data:`DEFAULT_RUNNER`, the real simulator).  If its
module has a ``warmup()`` function, the local backend calls it once before forking
and the Dask backend once on every worker (the shipped runner loads or compiles the
compiled kernels there); a ``warmup(specs)`` that takes an argument gets one pending
spec of each distinct controller and plant, so that it can prepare the kernels those
cases need (a distributed pipe's, a friction law's) once, not in every worker.

The result is a mapping with ``metrics`` ({name: float}) and optionally ``status``
(``"ok"``/``"failed"``), ``message``, ``units`` and ``series`` ({name: 1-D array}).
An exception in the runner records the case as failed with the exception's type and
text; the sweep goes on.
"""

from __future__ import annotations

import datetime as _dt
import importlib
import itertools
import json
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from .cases import iter_cells, unique_cases
from .store import (
    STATUS_FAILED,
    STATUS_OK,
    Journal,
    ResultArrays,
    check_target,
    consolidate,
    journal_path,
    series_path,
)
from .study import MAX_CASES, Study

__all__ = [
    "CONNECT_TIMEOUT",
    "DEFAULT_RUNNER",
    "MAX_ATTEMPTS",
    "SweepSummary",
    "resolve_runner",
    "run_batch",
    "run_sweep",
]

DEFAULT_RUNNER = "drillctl.sweep.runner:run_case"
"""The shipped case runner: one run of :func:`drillctl.simulate.simulate`."""

MAX_ATTEMPTS = 3
"""Worker deaths a case may cause before it is recorded as failed."""

CONNECT_TIMEOUT = 5.0
"""Seconds to wait for a Dask scheduler before giving up (s)."""

Runner = str | Callable[[Mapping[str, Any]], Mapping[str, Any]]


@dataclass(frozen=True, slots=True)
class SweepSummary:
    """What a call of :func:`run_sweep` did.

    ``n_cases`` distinct cases in the study, ``n_skipped`` already in the journal,
    ``n_stale`` of those in it recorded under another metrics version (run again),
    ``n_run`` run now, of which ``n_ok`` and ``n_failed``; ``wall_time`` (s) of the
    whole call and ``rate`` (cases/s) of the cases run now.
    """

    out: Path
    backend: str
    workers: int
    n_cells: int
    n_cases: int
    n_skipped: int
    n_run: int
    n_ok: int
    n_failed: int
    wall_time: float
    first_failure: str
    n_stale: int = 0

    @property
    def rate(self) -> float:
        return self.n_run / self.wall_time if self.wall_time > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {
            "out": str(self.out),
            "backend": self.backend,
            "workers": self.workers,
            "n_cells": self.n_cells,
            "n_cases": self.n_cases,
            "n_skipped": self.n_skipped,
            "n_run": self.n_run,
            "n_ok": self.n_ok,
            "n_failed": self.n_failed,
            "wall_time": self.wall_time,
            "rate": self.rate,
            "first_failure": self.first_failure,
            "n_stale": self.n_stale,
        }


def resolve_runner(runner: Runner) -> Callable[[Mapping[str, Any]], Mapping[str, Any]]:
    """The function named by ``"module:function"`` (or ``runner`` itself if callable)."""
    if callable(runner):
        return runner
    if not isinstance(runner, str) or runner.count(":") != 1:
        raise ConfigError(f"runner = {runner!r}: expected 'module:function'")
    modname, fname = runner.split(":")
    try:
        fn = getattr(importlib.import_module(modname), fname)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"runner = {runner!r} cannot be imported: {exc}") from None
    if not callable(fn):
        raise ConfigError(f"runner = {runner!r} is not a function")
    return fn


def _warmup_hook(runner: Runner) -> Callable[[], Any] | None:
    """The runner module's ``warmup()`` function, if it has one."""
    fn = resolve_runner(runner)
    hook = getattr(importlib.import_module(fn.__module__), "warmup", None)
    return hook if callable(hook) else None


def _warmup(runner: Runner, specs: list[dict[str, Any]]) -> None:
    """Call the runner module's ``warmup()`` before forking workers."""
    hook = _warmup_hook(runner)
    if hook is not None:
        _call_warmup(hook, specs)


def _call_warmup(hook: Callable[..., Any], specs: list[dict[str, Any]]) -> Any:
    """``hook(specs)`` if the hook takes an argument, else ``hook()``."""
    import inspect

    try:
        takes = bool(inspect.signature(hook).parameters)
    except (TypeError, ValueError):  # a builtin without a signature
        takes = False
    return hook(specs) if takes else hook()


def _representative(spec: Mapping[str, Any]) -> str:
    """What tells the kernels of two cases apart: their controller and plant."""
    return json.dumps(
        {k: spec.get(k) for k in ("controller", "plant")}, sort_keys=True, default=str
    )


def _now() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


def _failed(cid: str, message: str, wall: float = math.nan) -> dict[str, Any]:
    return {
        "case_id": cid,
        "status": STATUS_FAILED,
        "message": message,
        "metrics": {},
        "units": {},
        "wall_time": wall,
        "finished": _now(),
    }


def run_batch(runner: Runner, batch: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """Run ``[(case id, spec), ...]`` on this worker; one record per case, never raises
    for a case (its exception becomes a failed record)."""
    from .. import __version__

    fn = resolve_runner(runner)
    records = []
    for cid, spec in batch:
        t0 = time.perf_counter()
        try:
            result = fn(spec)
            metrics = {str(k): float(v) for k, v in dict(result.get("metrics", {})).items()}
            status = str(result.get("status", STATUS_OK))
            if status not in (STATUS_OK, STATUS_FAILED):
                raise ValueError(f"runner returned status {status!r}; expected 'ok' or 'failed'")
            rec = {
                "case_id": cid,
                "status": status,
                "message": str(result.get("message", "")),
                "metrics": metrics,
                "units": dict(result.get("units", {})),
                "wall_time": time.perf_counter() - t0,
                "finished": _now(),
            }
            series = result.get("series")
            if series:
                rec["series"] = {k: np.asarray(v, dtype=float) for k, v in series.items()}
        except Exception as exc:  # a case that fails for any reason is recorded, not raised
            text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            rec = _failed(
                cid, f"{type(exc).__name__}: {text}".rstrip(": "), time.perf_counter() - t0
            )
        rec["spec"] = spec
        rec["drillctl_version"] = __version__
        records.append(rec)
    return records


GUIDED_SPLIT = 4
"""A default batch holds at most 1/(GUIDED_SPLIT x workers) of the cases still to hand out."""


def _batches(
    cases: Iterator[tuple[str, dict[str, Any]]],
    size: int,
    *,
    total: int | None = None,
    workers: int = 1,
) -> Iterator[list[tuple[str, dict[str, Any]]]]:
    """Batches of ``size`` cases; with ``total`` (the number of cases) guided ones.

    Guided batches (OpenMP's ``schedule(guided)``) shrink as the sweep nears its end:
    each holds ``ceil(remaining / (GUIDED_SPLIT * workers))`` cases, at most ``size``, at
    least one.  Big batches early keep the per-task cost low; single cases at the end let
    the workers finish together instead of one running a last big batch alone.
    """
    remaining = total
    while True:
        n = size
        if remaining is not None:
            n = max(1, min(size, math.ceil(remaining / (GUIDED_SPLIT * workers))))
        chunk = list(itertools.islice(cases, n))
        if not chunk:
            return
        if remaining is not None:
            remaining -= len(chunk)
        yield chunk


class _Sink:
    """Writes records to the journal as they arrive, counts them, drives the progress bar."""

    def __init__(
        self,
        journal: Journal,
        out: Path,
        total: int,
        progress: bool | None,
        arrays: ResultArrays | None = None,
    ) -> None:
        self.journal = journal
        self.out = out
        self.arrays = arrays
        self.n_ok = 0
        self.n_failed = 0
        self.first_failure = ""
        self.bar = None
        if progress is None:
            progress = sys.stderr.isatty()
        if progress and total:
            import tqdm

            tqdm.tqdm.monitor_interval = 0  # no monitor thread (it would be forked into workers)
            self.bar = tqdm.tqdm(total=total, unit="case", dynamic_ncols=True, smoothing=0.05)

    def write(self, records: list[dict[str, Any]]) -> None:
        for rec in records:
            series = rec.pop("series", None)
            if series:
                d = series_path(self.out)
                d.mkdir(parents=True, exist_ok=True)
                tmp = d / f".tmp-{rec['case_id']}.npz"
                np.savez_compressed(tmp, **series)
                os.replace(tmp, d / f"{rec['case_id']}.npz")
            self.journal.record(rec)
            if self.arrays is not None:  # once in the journal, so consolidation need not read it
                self.arrays.add(rec)
            if rec["status"] == STATUS_OK:
                self.n_ok += 1
            else:
                self.n_failed += 1
                if not self.first_failure:
                    self.first_failure = f"case {rec['case_id']}: {rec['message']}"
        if self.bar is not None:
            self.bar.update(len(records))
            if self.n_failed:
                self.bar.set_postfix(failed=self.n_failed, refresh=False)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _exit_with_coordinator() -> None:
    """Worker initializer: exit when the coordinator dies.

    A coordinator killed without cleanup (``kill -9``, a lost terminal) leaves its workers
    blocked on the task queue forever, since each forked worker holds the queue's write end
    itself; a daemon thread notices the re-parenting and ends the worker.
    """
    import threading

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="drillctl-parent-watch", daemon=True).start()


def _run_local(runner: Runner, batches: Iterator[list], sink: _Sink, workers: int) -> None:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    method = "fork" if sys.platform.startswith("linux") else None
    ctx = multiprocessing.get_context(method)
    # A dead worker breaks the whole pool and every batch in flight with it, so the
    # culprit is unknown.  Those batches become suspects, split into single cases and
    # run one at a time, alone, on a fresh pool: a case that kills its worker there is
    # the culprit, and is recorded as failed after MAX_ATTEMPTS deaths.
    suspects: list[tuple[str, dict[str, Any]]] = []
    deaths: dict[str, int] = {}
    died = f"its worker process died {MAX_ATTEMPTS} times (crash or out of memory)"
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=ctx, initializer=_exit_with_coordinator
    )
    in_flight: dict[Any, list] = {}
    unsent: list[list] = []  # batches refused by a pool that had just broken
    exhausted = False

    def submit(batch: list) -> bool:
        try:
            in_flight[pool.submit(run_batch, runner, batch)] = batch
        except BrokenProcessPool:
            unsent.append(batch)
            return False
        return True

    try:
        while True:
            broken = False
            if suspects:
                if not in_flight:
                    case = suspects.pop()
                    if not submit([case]):
                        unsent.pop()
                        suspects.append(case)
                        broken = True
            else:
                while not broken and len(in_flight) < 2 * workers:
                    batch = unsent.pop() if unsent else None if exhausted else next(batches, None)
                    if batch is None:
                        exhausted = True
                        break
                    broken = not submit(batch)
            if not broken:
                if not in_flight:
                    if exhausted and not suspects and not unsent:
                        break
                    continue
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for fut in done:
                    batch = in_flight.pop(fut)
                    try:
                        sink.write(fut.result())
                    except BrokenProcessPool:
                        broken = True
                        if len(batch) == 1 and not in_flight:  # ran alone: the culprit
                            cid = batch[0][0]
                            deaths[cid] = deaths.get(cid, 0) + 1
                            if deaths[cid] >= MAX_ATTEMPTS:
                                sink.write([_failed(cid, died)])
                                continue
                        suspects.extend(batch)
            if broken:
                for batch in in_flight.values():
                    suspects.extend(batch)
                in_flight.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = ProcessPoolExecutor(
                    max_workers=workers, mp_context=ctx, initializer=_exit_with_coordinator
                )
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _connect(scheduler: str) -> Any:
    """A :class:`distributed.Client` of the scheduler at ``scheduler``, or a ConfigError
    within :data:`CONNECT_TIMEOUT` seconds that says why."""
    try:
        from distributed import Client
    except ImportError:  # an install without the dask extra
        raise ConfigError(
            "--scheduler needs dask.distributed, which the base install leaves out: "
            "pip install 'drillctl[dask]'"
        ) from None
    example = "e.g. tcp://127.0.0.1:8786"
    if not isinstance(scheduler, str) or ":" not in scheduler.split("://")[-1]:
        raise ConfigError(
            f"scheduler = {scheduler!r}: expected a Dask scheduler address with a port ({example})"
        )
    try:
        return Client(scheduler, timeout=f"{CONNECT_TIMEOUT:g}s")
    except Exception as exc:  # OSError, TimeoutError, ValueError, or garbage from a non-scheduler
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(
            f"scheduler = {scheduler!r}: cannot connect within {CONNECT_TIMEOUT:g} s ({reason}); "
            f"expected the address of a running Dask scheduler ({example})"
        ) from None


def _run_dask(
    runner: Runner,
    batches: Iterator[list],
    sink: _Sink,
    client: Any,
    specs: list[dict[str, Any]] | None = None,
) -> int:
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    workers = max(1, sum(client.nthreads().values()))
    hook = _warmup_hook(runner)
    if hook is not None:
        # every worker loads the compiled kernels once, up front
        client.run(_call_warmup, hook, list(specs or []))
    ac = as_completed()
    pending: dict[Any, list] = {}

    def submit() -> bool:
        batch = next(batches, None)
        if batch is None:
            return False
        fut = client.submit(
            run_batch,
            runner,
            batch,
            pure=False,
            key=f"drillctl-case-{batch[0][0]}-{len(pending)}-{time.monotonic_ns()}",
        )
        pending[fut.key] = batch
        ac.add(fut)
        return True

    for _ in range(2 * workers):
        if not submit():
            break
    for fut in ac:
        batch = pending.pop(fut.key)
        try:
            sink.write(fut.result())
        except KilledWorker:
            sink.write(
                [
                    _failed(
                        cid, "dask: the worker running this case died repeatedly (KilledWorker)"
                    )
                    for cid, _ in batch
                ]
            )
        fut.release()
        submit()
    return workers


def _todo(study: Study, done: set[str]) -> Iterator[tuple[str, dict[str, Any]]]:
    """The cases of ``study`` not in ``done``, in grid order, lazily."""
    return ((cid, spec) for cid, spec in unique_cases(study) if cid not in done)


def _check_gain_axes(study: Study) -> None:
    """Build each controller once per value of its gain axes (base plant and drive), so
    that a bad gain is one ConfigError now, naming the axis, not a failed case per cell."""
    from ..controllers import make_controller
    from ..parameters import DrillstringParameters, DriveParameters

    gain_axes = [a for a in study.axes if a.kind == "controller"]
    if not gain_axes:
        return
    plant = DrillstringParameters.from_mapping(study.plant)
    drive = DriveParameters.from_mapping(study.drive)
    for a in gain_axes:
        name = str(a.controller)
        base = dict(study.controller_tables.get(name, {}))
        for v in a.values:
            try:
                make_controller(name, plant, drive, {name: {**base, a.key: v}})
            except ConfigError as exc:
                raise ConfigError(f"axis {a.name} = {v!r}: {exc}") from None


def run_sweep(
    study: Study,
    out: str | Path | None = None,
    *,
    runner: Runner = DEFAULT_RUNNER,
    workers: int | None = None,
    scheduler: str | None = None,
    batch_size: int | None = None,
    progress: bool | None = None,
    max_cases: int = MAX_CASES,
) -> SweepSummary:
    """Run every case of ``study`` not yet in the store ``out``'s journal, then consolidate.

    Parameters
    ----------
    study : Study
    out : path, optional
        The Zarr store (default ``study.output``, else ``<study.name>.zarr``).
    runner : "module:function" or callable
        The case runner (see the module docstring); default the real simulator.
    workers : int, optional
        Local worker processes (default: all cores).  Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://127.0.0.1:8786``): run there instead.
    batch_size : int, optional
        Cases per task (default: guided, up to 16 cases a task early on and single
        cases at the end, so that every worker is busy to the end).
    progress : bool, optional
        Progress bar with rate and ETA; default on when stderr is a terminal.
    max_cases : int
        Largest grid (cells, :attr:`Study.n_cells`) run; a larger one is refused before
        anything is expanded or written (default :data:`~.study.MAX_CASES`).

    Returns
    -------
    SweepSummary

    Interrupting (Ctrl-C, SIGTERM, SIGKILL) loses only the cases still running; call
    again with the same arguments to finish.
    """
    t0 = time.perf_counter()
    if isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1:
        raise ConfigError(f"max_cases = {max_cases!r}: expected a whole number >= 1")
    if study.n_cells > max_cases:
        shape = " x ".join(f"{n} {name}" for n, name in zip(
            study.shape, ("controllers", *(a.name for a in study.axes)), strict=True))  # fmt: skip
        raise ConfigError(
            f"the grid has {study.n_cells:,} cells ({shape}); expected at most "
            f"{max_cases:,}: every cell is expanded before the first case runs and held in "
            "the store; coarsen an axis, or raise the limit (drillctl sweep --max-cases N)"
        )
    out = Path(out if out is not None else (study.output or f"{study.name}.zarr"))
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ConfigError(f"workers = {workers!r}: expected a whole number >= 1")
    if batch_size is not None and (not isinstance(batch_size, int) or batch_size < 1):
        raise ConfigError(f"batch_size = {batch_size!r}: expected a whole number >= 1")
    resolve_runner(runner)  # fail now, not in every worker
    check_target(out, study)
    _check_gain_axes(study)
    # Connect before touching the store, so that a wrong address leaves nothing behind.
    client = _connect(scheduler) if scheduler is not None else None
    try:
        journal = Journal(journal_path(out)).create()
        journal.write_study(study)
    except OSError as exc:
        raise ConfigError(
            f"--out {str(out)!r}: cannot create its journal {str(journal_path(out))!r} "
            f"({exc.strerror or exc}); expected a store path in a writable directory"
        ) from None
    done, stale = journal.scan()
    n_cases = 0
    n_todo = 0
    kinds: dict[str, dict[str, Any]] = {}  # one pending spec per controller and plant
    # The cells are placed now, and each record is entered as it is written, so that
    # consolidation reads only the records of earlier runs.
    arrays = ResultArrays(study)
    for cell in iter_cells(study):
        if arrays.place(cell.index, cell.case_id):
            n_cases += 1
            if cell.case_id not in done:
                n_todo += 1
                kinds.setdefault(_representative(cell.spec), cell.spec)
    backend = "local" if scheduler is None else "dask"
    if client is None:
        n_workers = workers or os.cpu_count() or 1
    else:
        n_workers = max(1, sum(client.nthreads().values()))
    if batch_size is None:
        # Guided: up to 16 cases a batch (so that a kill loses little), shrinking to
        # single cases at the end (see _batches).
        batches = _batches(_todo(study, done), 16, total=n_todo, workers=n_workers)
    else:
        batches = _batches(_todo(study, done), batch_size)
    sink = _Sink(journal, out, n_todo, progress, arrays)
    try:
        if n_todo:
            if scheduler is None:
                _warmup(runner, list(kinds.values()))
                _run_local(runner, batches, sink, n_workers)
            else:
                n_workers = _run_dask(runner, batches, sink, client, list(kinds.values()))
    finally:
        if client is not None:
            client.close()
        sink.close()
        consolidate(study, out, journal, arrays)
    return SweepSummary(
        out=out,
        backend=backend,
        workers=n_workers,
        n_cells=study.n_cells,
        n_cases=n_cases,
        n_skipped=n_cases - n_todo,
        n_run=sink.n_ok + sink.n_failed,
        n_ok=sink.n_ok,
        n_failed=sink.n_failed,
        wall_time=time.perf_counter() - t0,
        first_failure=sink.first_failure,
        n_stale=len(stale),
    )
