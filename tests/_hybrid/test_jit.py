"""The kernel's compile options and cache stamp."""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest
from numba.core.caching import NullCache
from numba.core.registry import CPUDispatcher

from drillctl import _hybrid
from drillctl._hybrid.jit import kernel_sources


def _kernel_modules():
    for info in pkgutil.iter_modules(_hybrid.__path__):
        yield importlib.import_module(f"{_hybrid.__name__}.{info.name}")


def test_cache_stamp_covers_every_module_compiled_into_the_kernel() -> None:
    """numba keys a cache entry by the function's own file: every file whose compiled
    functions the kernel calls must be in the stamp, or an edit there would leave a
    stale kernel in the cache."""
    stamped = {p.resolve() for p in kernel_sources()}
    for mod in _kernel_modules():
        assert Path(mod.__file__).resolve() in stamped, mod.__name__
        for name, value in vars(mod).items():
            if isinstance(value, CPUDispatcher):
                home = sys.modules[value.py_func.__module__].__file__
                assert Path(home).resolve() in stamped, f"{mod.__name__}.{name}"


def test_only_the_entry_points_are_cached_and_callable_from_python() -> None:
    """Internal functions get no Python wrapper and no cache entry of their own (their
    code is in the entry points'); the step loop and what it calls are compiled without
    reference counting."""
    entry = {"advance", "run_linear_law", "run_mpc_law", "mpc_step", "new_mpc_work", "solve_qp"}
    seen = set()
    for mod in _kernel_modules():
        for name, value in vars(mod).items():
            if not isinstance(value, CPUDispatcher) or value.py_func.__module__ != mod.__name__:
                continue
            seen.add(name)
            opts = value.targetoptions
            cached = not isinstance(value._cache, NullCache)
            if name in entry:
                assert cached and not opts.get("no_cpython_wrapper", False), name
            else:
                assert not cached, name
                assert opts.get("no_cpython_wrapper") and opts.get("no_cfunc_wrapper"), name
    assert entry <= seen
    assert _hybrid.loop.integrate.targetoptions.get("_nrt") is False
    from drillctl._hybrid import mpc_law, qp

    assert mpc_law.mpc_sample.targetoptions.get("_nrt") is False  # the MPC's sample, and
    assert qp._solve.targetoptions.get("_nrt") is False  # its QP, in the loop: no refcounts


_RUN = """
import hashlib, sys
import drillctl._hybrid.workspace as ws
if {normal}:
    ws.load_cached = lambda kernel, args: False  # numba's own first-call path
from drillctl._hybrid import warm_up
warm_up("advance")
lean = "numba.np.arraymath" not in sys.modules  # numba's registries never set up
import drillctl
from drillctl.scenario import Scenario
res = drillctl.simulate(scenario=Scenario(table_speed=6.5, t_end=20.0, initial="steady"))
h = hashlib.sha1(res.states.tobytes() + res.time.tobytes())
print(lean, h.hexdigest(), res.counters["events_total"])
"""


def _run(normal: bool) -> list[str]:
    code = _RUN.format(normal=normal)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.split()


def test_a_kernel_loaded_without_numbas_compiler_setup_runs_the_same_bit_for_bit() -> None:
    """jit.load_cached skips numba's registries (and their scipy.linalg import) when the
    kernel is in the cache; the run is the same as through numba's own loading."""
    from drillctl._hybrid import warm_up

    warm_up("advance")  # fills the cache if this is the first compile
    lean, digest, events = _run(normal=False)
    normal, digest_normal, _ = _run(normal=True)
    assert lean == "True" and normal == "False"
    assert digest == digest_normal and int(events) > 100  # an impacting run


def test_the_cache_next_to_the_sources_is_used_when_numba_looks_elsewhere(tmp_path) -> None:
    """With NUMBA_CACHE_DIR pointing at an empty directory (as for a read-only install,
    where numba cannot use the package's own __pycache__), the kernel written next to
    the sources — what the install shipped — is still loaded, not compiled."""
    from drillctl._hybrid import warm_up
    from drillctl._hybrid.loop import advance

    if os.environ.get("NUMBA_CACHE_DIR"):
        pytest.skip("this session's numba cache is not next to the sources")
    warm_up("advance")
    here = Path(advance.py_func.__code__.co_filename).parent / "__pycache__"
    if not any(here.glob("loop.advance-*.nbi")):
        pytest.skip("no cache next to the sources (read-only tree)")
    code = "import sys; from drillctl._hybrid import warm_up; warm_up('advance'); "
    code += "print('numba.np.arraymath' not in sys.modules)"  # True: loaded, not compiled
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == "True"
    assert not any(tmp_path.rglob("*.nbi"))  # nothing compiled into numba's own directory
