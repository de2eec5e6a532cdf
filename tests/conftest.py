"""Shared test helpers: integration-test gating.

Integration tests (real ParaView, Chromium, Mesa) skip with a reason saying how to get what is
missing -- except when FILVTK_REQUIRE_INTEGRATION=1 (CI), where any skipped test fails the run.
"""

from __future__ import annotations

import ctypes.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def short_run(example: str, overrides: dict, env: dict, absent: bool = False) -> dict:
    """``examples/<example>`` with ``overrides`` stepped to its end in a subprocess with
    ``env`` (``absent``: as where numba is not installed, its import made to fail): the final
    state ``u`` (pairs of floats), whether numba was imported, and filvtk.jit's backend."""
    code = (("import sys; sys.modules['numba'] = None\n" if absent else "")
            + "import json, sys, filvtk\n"
            "from filvtk.simulation import Simulation\n"
            f"s = Simulation(filvtk.load_scene(sys.argv[1], overrides={overrides!r}), "
            "progress=False)\n"
            "s.advance(s.total_steps)\n"
            "print(json.dumps({'u': [[z.real, z.imag] for z in s.stepper.u], "
            "'numba': sys.modules.get('numba') is not None, 'jit': filvtk.jit.backend()}))\n")
    out = subprocess.run([sys.executable, "-c", code, str(EXAMPLES / example)], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])
REQUIRED = os.environ.get("FILVTK_REQUIRE_INTEGRATION") == "1"
HOW = "run 'make test' as root, or: sudo bash scripts/system-deps.sh"

_CHECKS = {
    "paraview": lambda: shutil.which("pvpython") and shutil.which("pvbatch"),
    "xvfb": lambda: shutil.which("xvfb-run"),
    "chromium": lambda: shutil.which("chromium"),
    "egl": lambda: ctypes.util.find_library("EGL") or ctypes.util.find_library("OSMesa"),
}


def need(*what: str) -> None:
    """Skip (or, in CI, fail) unless every named integration component is present."""
    missing = [w for w in what if not _CHECKS[w]()]
    if missing:
        msg = f"needs {', '.join(missing)}: {HOW}"
        if REQUIRED:
            pytest.fail(f"FILVTK_REQUIRE_INTEGRATION=1 but {msg}")
        pytest.skip(msg)


def pytest_sessionfinish(session, exitstatus):
    """In CI a skipped test is a failure: nothing may silently not run."""
    if not REQUIRED:
        return
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    skipped = reporter.stats.get("skipped", []) if reporter else []
    if skipped:
        reporter.write_line(f"FILVTK_REQUIRE_INTEGRATION=1: {len(skipped)} test(s) skipped; "
                            "failing the run", red=True)
        session.exitstatus = 1
