"""examples/notebooks/clover.ipynb, executed as Jupyter would (nbclient, this venv's ipykernel).

It must run without an error, print the clover's twist turning into writhe with the link kept
at 5, plot the diagnostics and show a frame through pyvista's static backend: two PNG pictures
that are not blank.
"""

from __future__ import annotations

import base64
import io
import re

import imageio.v2 as imageio
import numpy as np
import pytest
from conftest import EXAMPLES, need

NOTEBOOK = EXAMPLES / "notebooks" / "clover.ipynb"


@pytest.fixture(scope="module")
def executed():
    need("egl")
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOK.parent)}}).execute()
    return nb


def outputs(nb, kind: str) -> list:
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
            if o.output_type == kind]


def test_the_stored_notebook_has_no_outputs():
    import nbformat

    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.outputs for c in nb.cells if c.cell_type == "code")


def test_it_runs_the_clover_and_keeps_the_link(executed):
    assert not outputs(executed, "error")
    text = "".join(o.text for o in outputs(executed, "stream") if o.name == "stdout")
    m = re.search(r"(\d+) frames up to t = 2; Tw = ([\d.]+), Wr = ([\d.]+), Lk = ([\d.]+)", text)
    assert m, text
    frames, tw, wr, lk = int(m[1]), float(m[2]), float(m[3]), float(m[4])
    assert frames == 21
    assert wr > 1.0 and tw < 4.0                     # twist has turned into writhe
    assert tw + wr == pytest.approx(5.0, abs=2e-3) and lk == pytest.approx(5.0, abs=1e-3)
    drift = float(re.search(r"largest change of Lk: ([\d.e+-]+)", text)[1])
    assert drift < 1e-3


def test_it_plots_the_diagnostics_and_shows_a_frame(executed):
    pictures = [imageio.imread(io.BytesIO(base64.b64decode(o.data["image/png"])))
                for o in outputs(executed, "display_data") if "image/png" in o.data]
    assert len(pictures) == 2                        # matplotlib's figure, pyvista's frame
    for picture in pictures:
        rgb = np.asarray(picture)[..., :3].astype(float)
        assert rgb.std() > 10.0
    frame = np.asarray(pictures[1])[..., :3].astype(float)
    assert frame.shape[:2] == (400, 640)
    coloured = np.abs(frame - frame.mean(axis=2, keepdims=True)).sum(axis=2) > 60
    assert 0.02 < coloured.mean() < 0.6              # a coloured tube, not the whole picture
