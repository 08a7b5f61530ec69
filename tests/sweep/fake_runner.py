"""A deterministic stand-in case runner for the sweep-engine tests (holds no tests itself).

``fake_run(spec)`` returns metrics that are closed-form functions of the case's
w0, wa, wr and friction coefficient, so a test can check every stored value
against the formula.  It fails on purpose where a real simulator might:

* ``w0 >= FAIL_W0`` raises ``FloatingPointError`` (an exception in the runner);
* ``wr == BAD_STATUS_WR`` returns ``status = "failed"`` (a run that ended badly).

Environment variables (read per call, so subprocesses and dask workers see them):
``FAKE_RUNNER_DELAY`` (s) sleeps per case; ``FAKE_RUNNER_LOG`` (a directory) gets one
empty file per call, named ``<w0>_<wa>_<wr>_<pid>_<n>``, to count executions.
"""

from __future__ import annotations

import itertools
import math
import os
import time
from pathlib import Path

FAIL_W0 = 14.0
BAD_STATUS_WR = 3.0
_calls = itertools.count()


def expected_ssi(w0: float, wa: float, wr: float, mu: float) -> float:
    return abs(math.sin(w0 * 0.7 + wr)) * (1.0 + wa) * mu / 0.3


def expected_stick(w0: float, wa: float, wr: float, mu: float) -> float:
    return max(0.0, 0.5 - 0.05 * w0 + 0.02 * wa)


def fake_run(spec):
    sc = spec["scenario"]
    w0, wa, wr = sc["table_speed"], sc["speed_amplitude"], sc["speed_frequency"]
    mu = spec["plant"]["friction_coefficient"]
    log = os.environ.get("FAKE_RUNNER_LOG")
    if log:
        Path(log, f"{w0:g}_{wa:g}_{wr:g}_{spec['controller']}_{os.getpid()}_{next(_calls)}").touch()
    delay = float(os.environ.get("FAKE_RUNNER_DELAY", "0"))
    if delay:
        time.sleep(delay)
    if w0 >= FAIL_W0:
        raise FloatingPointError(f"step size underflow at t = {w0 / 10:.3g} s")
    if wr == BAD_STATUS_WR:
        return {"status": "failed", "message": "max_steps: step limit reached", "metrics": {}}
    gain = 0.5 if spec["controller"] == "pi" else 1.0
    series = {}
    if spec["keep_series"]:
        t = [0.1 * k for k in range(11)]
        series = {"time": t, "bit_speed": [w0 + math.sin(x) for x in t]}
    return {
        "series": series,
        "metrics": {
            "ssi": gain * expected_ssi(w0, wa, wr, mu),
            "stick_fraction": gain * expected_stick(w0, wa, wr, mu),
            "r_max": 0.1 * w0,
            "impact_rate": 0.0 if w0 < 8 else 0.5,
            "backward_whirl_fraction": 0.8 if w0 > 10 else 0.0,
            "forward_whirl_fraction": 0.0,
            "contact_fraction": 0.0,
        },
        "units": {"ssi": "1"},
    }


CRASH_W0 = 7.0


def crash_run(spec):
    """``fake_run``, except that the case at ``w0 == CRASH_W0`` kills its own process."""
    if spec["scenario"]["table_speed"] == CRASH_W0:
        import signal

        os.kill(os.getpid(), signal.SIGKILL)
    return fake_run(spec)


def unit_run(spec):
    """``fake_run``, with a unit for ``ssi`` that names the case: which record a store's
    unit attribute came from is visible."""
    out = fake_run(spec)
    sc = spec["scenario"]
    out["units"] = {"ssi": f"1 (w0 = {sc['table_speed']:g}, wr = {sc['speed_frequency']:g})"}
    return out
