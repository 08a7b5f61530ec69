"""Build hook: compile the numba kernels while drillctl is installed.

A cold numba compile of the kernels takes 10–25 s; a user's first ``drillctl simulate``
after ``pip install`` used to pay it.  This hook runs the kernels' warm-up
(``drillctl._hybrid.warm_up``) in the build environment, so that numba's cache files
are there before the first command:

* ``pip install .`` (a wheel): the package is copied to a scratch directory, compiled
  there, and the cache files of the kernel's entry points (``drillctl._hybrid.KERNELS``:
  ``loop.advance``, ``linear_law.run_linear_law``, ``mpc_law.run_mpc_law`` and
  ``mpc_law.mpc_step``) and its source stamp go into the
  wheel next to the sources (``drillctl/_hybrid/__pycache__``).  Valid entries already in the source
  tree (from an editable install or a test run) are copied first and only loaded, so a
  second build does not compile again.
* ``pip install -e .`` (editable): compiled in the source tree, where the package runs
  from.

numba keys a cache entry by the source file's content hash, the numba and Python
versions and the CPU (``numba/core/caching.py``), not by the file's path or time, so
the entries stay valid after installation wherever those match.  Anywhere they do not
(another CPU, another numba, ``NUMBA_CACHE_DIR`` pointing elsewhere, a read-only
install), numba ignores them and compiles on first use, as without this hook.

The hook never fails an install: without numba in the build environment, on a compile
error or after ``DRILLCTL_KERNEL_BUILD_TIMEOUT`` seconds (default 900) it says so and
builds the package without the cache.  ``DRILLCTL_NO_KERNEL_CACHE=1`` skips it (for a
wheel meant for other machines).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

WARM_UP = (
    "import drillctl._hybrid as h\nfor k in h.KERNELS:\n    h.warm_up(k)\n"
    "h.warm_up('advance', pipe=True, friction=True)"
)
"""What runs need compiled: every kernel entry point of the paper's lumped string (the
open loop, the compiled closed loop) and the open loop of a distributed pipe with a
friction bit (the field preset's plant; ≈ 25 s more on 2 cores).  Other specialisations
compile on first use, with a one-line notice."""


def _shipped(name: str) -> bool:
    """Files of ``drillctl/_hybrid/__pycache__`` that go into a wheel: the entry points'
    cache index and data (only they have cache entries) and the source stamp that keeps
    them from being cleared."""
    return name.endswith((".nbi", ".nbc")) or name.startswith("kernel.deps-")


class KernelCacheHook(BuildHookInterface):  # type: ignore[type-arg]
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        self._scratch: str | None = None
        if self.target_name != "wheel" or os.environ.get("DRILLCTL_NO_KERNEL_CACHE"):
            return
        if importlib.util.find_spec("numba") is None:
            self.app.display_warning(
                "drillctl: numba is not in the build environment; the kernels compile on first use"
            )
            return
        src = Path(self.root, "src")
        try:
            if version == "editable":
                self._compile(src, keep_cache_dir=True)
                return
            self._scratch = tempfile.mkdtemp(prefix="drillctl-kernels-")
            scratch = Path(self._scratch)
            shutil.copytree(
                src / "drillctl", scratch / "drillctl",
                ignore=shutil.ignore_patterns("*.pyc", "*.nbi", "*.nbc", "*.deps-*"),
            )  # fmt: skip
            cache = Path("drillctl", "_hybrid", "__pycache__")
            for f in (src / cache).glob("*") if (src / cache).is_dir() else ():
                if _shipped(f.name):  # reuse what the tree already compiled
                    shutil.copy2(f, scratch / cache / f.name)
            self._compile(scratch, keep_cache_dir=False)
            for f in sorted((scratch / cache).iterdir()):
                if _shipped(f.name):
                    build_data["force_include"][str(f)] = (cache / f.name).as_posix()
        except Exception as exc:  # never fail an install for this
            self.app.display_warning(
                f"drillctl: kernels not precompiled ({exc}); they compile on first use"
            )

    def finalize(self, version: str, build_data: dict[str, Any], artifact_path: str) -> None:
        if getattr(self, "_scratch", None):
            shutil.rmtree(self._scratch, ignore_errors=True)

    def _compile(self, path: Path, *, keep_cache_dir: bool) -> None:
        """Run the warm-up with the package at ``path`` first on the import path (and
        this build environment's numba after it)."""
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([str(path), *(p for p in sys.path if p)])
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        if not keep_cache_dir:
            env.pop("NUMBA_CACHE_DIR", None)  # the cache must land next to the sources
        timeout = float(os.environ.get("DRILLCTL_KERNEL_BUILD_TIMEOUT", "900"))
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-c", WARM_UP], env=env, cwd=str(path), capture_output=True,
            text=True, timeout=timeout,
        )  # fmt: skip
        if out.returncode != 0:
            tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"warm-up exited with {out.returncode}: {tail}")
        self.app.display_info(
            f"drillctl: kernels compiled or loaded in {time.perf_counter() - t0:.1f} s"
        )
