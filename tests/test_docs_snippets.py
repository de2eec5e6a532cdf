"""The Python examples of the README and the guides run as they stand, twice in a row (a
second run, or one after ``make demo``, must not trip over the folders the first one left)."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT


def _blocks(page: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), flags=re.S)


#: (page, block index, what the block must have written, relative to the working folder)
SNIPPETS = [("README.md", 0, "out/clover_t4/state.h5"),
            ("docs/index.md", 0, "out/clover_t4/state.h5"),
            ("docs/interface.md", 0, "out/clover_t4/state.h5")]


@pytest.mark.parametrize("page, index, wrote", SNIPPETS, ids=[s[0] for s in SNIPPETS])
def test_the_documented_snippet_runs_twice(tmp_path, page, index, wrote):
    code = _blocks(page)[index]
    assert "import filvtk" in code
    (tmp_path / "examples").symlink_to(ROOT / "examples")       # the paths are the repo's
    env = dict(os.environ, PYVISTA_OFF_SCREEN="true")           # mesh.plot draws off-screen
    for attempt in (1, 2):
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              cwd=tmp_path, env=env, timeout=300)
        assert proc.returncode == 0, f"run {attempt}: {proc.stderr[-2000:]}"
        assert (tmp_path / wrote).is_file()
