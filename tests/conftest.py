"""Shared test helpers: integration-test gating.

Integration tests (real ParaView, Chromium, Mesa) skip with a reason saying how to get what is
missing -- except when FILVTK_REQUIRE_INTEGRATION=1 (CI), where any skipped test fails the run.
"""

from __future__ import annotations

import ctypes.util
import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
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
