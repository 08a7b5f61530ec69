"""Sweeps: studies over ω0, ωa, ωr and any parameter or gain; stores, maps, reports.

* :mod:`~drillctl.sweep.study` — the study file (TOML) and its validation;
* :mod:`~drillctl.sweep.cases` — case specs and their deterministic ids;
* :mod:`~drillctl.sweep.engine` — local process pool or Dask cluster, resumable;
* :mod:`~drillctl.sweep.store` — the crash-safe journal and the labelled Zarr store;
* :mod:`~drillctl.sweep.runner` — the shipped case runner (one simulation);
* :mod:`~drillctl.sweep.regimes` — regime labels and their thresholds;
* :mod:`~drillctl.sweep.maps` and :mod:`~drillctl.sweep.report` — figures and HTML/PDF.

``docs/studies.md`` is the user's guide.  matplotlib, dask and the simulator are
imported only by the functions that need them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .cases import case_id, case_spec, iter_cells, unique_cases
    from .engine import DEFAULT_RUNNER, SweepSummary, run_sweep
    from .regimes import classify, classify_arrays, regime_label
    from .store import Journal, consolidate, journal_path, open_store
    from .study import OPEN_LOOP, Axis, Study, load_study, parse_axis

# The names below are resolved on first use (PEP 562), so that importing one submodule —
# as every ``drillctl`` command's parser does for ``study.MAX_CASES`` — does not load the
# engine, the store and tqdm with it.
_LAZY = {
    "case_id": "cases",
    "case_spec": "cases",
    "iter_cells": "cases",
    "unique_cases": "cases",
    "DEFAULT_RUNNER": "engine",
    "SweepSummary": "engine",
    "run_sweep": "engine",
    "classify": "regimes",
    "classify_arrays": "regimes",
    "regime_label": "regimes",
    "Journal": "store",
    "consolidate": "store",
    "journal_path": "store",
    "open_store": "store",
    "OPEN_LOOP": "study",
    "Axis": "study",
    "Study": "study",
    "load_study": "study",
    "parse_axis": "study",
}

__all__ = [
    "DEFAULT_RUNNER",
    "OPEN_LOOP",
    "Axis",
    "Journal",
    "Study",
    "SweepSummary",
    "case_id",
    "case_spec",
    "classify",
    "classify_arrays",
    "consolidate",
    "iter_cells",
    "journal_path",
    "load_study",
    "open_store",
    "parse_axis",
    "regime_label",
    "run_sweep",
    "unique_cases",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
