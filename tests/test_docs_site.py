"""The documentation site (``make docs``): MkDocs builds it from docs/ and the docstrings with
warnings as errors (a broken link, a page left out of the navigation, a docstring the API
reference cannot read), and the pages are there."""

from __future__ import annotations

import html
import importlib.util
import os
import re
import subprocess
import sys

import pytest
from conftest import ROOT


def _extension():
    spec = importlib.util.spec_from_file_location("griffe_filvtk",
                                                  ROOT / "scripts" / "griffe_filvtk.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "WARNING" not in proc.stderr, proc.stderr
    return out


def text(path) -> str:
    return re.sub(r"\s+", " ", html.unescape(re.sub(r"<[^>]+>", " ", path.read_text())))


def test_every_guide_is_a_page(site):
    for guide in sorted((ROOT / "docs").glob("*.md")):
        name = "" if guide.stem == "index" else guide.stem + "/"
        assert (site / name / "index.html").is_file(), guide.name
    assert "filvtk Simulation" in text(site / "paraview" / "index.html")


def test_the_api_reference_is_made_from_the_docstrings(site):
    scene = text(site / "api" / "scene" / "index.html")
    assert "load_scene" in scene and "Read, validate and resolve a scene file." in scene
    render = text(site / "api" / "render" / "index.html")
    assert "SeriesView" in render and "render_movie" in render and "ColourRange" in render
    assert ":class:" not in render and ":func:" not in render       # roles made code
    # "name : description" items: the description is not shown as a type
    assert "look ( Look | None , default: None ) – colour map, colour range" in render


def test_the_extension_splits_description_items_and_keeps_types():
    rewrite = _extension().rewrite
    doc = ("Text with :class:`~filvtk.look.Look` and :func:`filvtk.run`.\n\nParameters\n"
           "----------\nsize : (width, height) in pixels\n    more words\n"
           "frame_time : float\nmode : str | None\n")
    out = rewrite(doc)
    assert "`Look` and `filvtk.run`" in out
    assert "size\n    (width, height) in pixels\n    more words" in out
    assert "frame_time : float" in out and "mode : str | None" in out
