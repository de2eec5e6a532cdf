"""Helpers of the dashboard's browser tests (tests/test_app*.py): a real ``filvtk serve`` on a
free loopback port, real Chromium driving it (Playwright), and small output and sweep folders
made by real runs.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import re
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
VIEWPORT = {"width": 1400, "height": 900}
SHOTS = Path(os.environ.get("FILVTK_SCREENSHOTS", "")) if os.environ.get(
    "FILVTK_SCREENSHOTS") else None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def http_status(url: str, headers: dict | None = None) -> int:
    request = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=5) as response:
            return response.status
    except urllib.error.HTTPError as err:
        return err.code


@contextlib.contextmanager
def serve(data: Path, log_path: Path, *args: str):
    """``filvtk serve --quick --data DATA ARGS...`` on a free port until the block ends;
    yields ``{"url": the URL it printed (with its token), "port", "log"}`` once
    127.0.0.1:port answers that URL's query."""
    port = free_port()
    log = open(log_path, "w+b")
    proc = subprocess.Popen([sys.executable, "-m", "filvtk", "serve", "--port", str(port),
                             "--data", str(data), "--quick", *args], stdout=log,
                            stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    deadline = time.monotonic() + 90
    url = None
    try:
        while url is None:
            log.seek(0)
            found = re.search(rb"filvtk dashboard: (http://\S+)", log.read())
            query = found.group(1).decode().partition("?")[2] if found else ""
            probe = f"http://127.0.0.1:{port}/" + (f"?{query}" if query else "")
            if found and http_status(probe) < 400:         # the printed host may be a name
                url = found.group(1).decode()
            elif proc.poll() is not None or time.monotonic() > deadline:
                log.seek(0)
                pytest.fail(f"filvtk serve did not start:\n{log.read().decode()}")
            else:
                time.sleep(0.3)
        yield {"url": url, "port": port, "log": log_path, "data": data}
    finally:
        proc.terminate()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@contextlib.contextmanager
def browser(*args: str):
    """A headless Chromium (Playwright), with the extra command-line ``args``."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM,
                                     args=["--no-sandbox", "--disable-gpu", *args])
        try:
            yield chromium
        finally:
            chromium.close()


class Console:
    """The console errors, page errors and failed HTTP responses of a page."""

    def __init__(self, page):
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(f"console {m.type}: {m.text}")
                if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(f"page error: {e}"))
        page.on("response", lambda r: self.errors.append(
            f"HTTP {r.status} {r.request.method} {r.url}") if r.status >= 400 else None)


def open_page(where, url: str):
    """A page of 1400 x 900 at ``url`` (in a new context of the browser ``where``, or in the
    context ``where``), the dashboard loaded (the run bar shown), with its :class:`Console`
    as ``page.console``."""
    if hasattr(where, "new_context"):
        page = where.new_page(viewport=VIEWPORT, accept_downloads=True)
    else:
        page = where.new_page()
    page.set_default_timeout(30_000)
    page.console = Console(page)
    page.goto(url)
    page.wait_for_selector("#run-bar")
    return page


def shot(page, name: str, base: Path, locator: str | None = None) -> Path:
    """A screenshot (of the page, or of ``locator``) into ``base`` (and FILVTK_SCREENSHOTS)."""
    path = base / f"{name}.png"
    target = page.locator(locator) if locator else page
    png = target.screenshot(path=str(path))
    if SHOTS is not None:
        SHOTS.mkdir(parents=True, exist_ok=True)
        (SHOTS / path.name).write_bytes(png)
    return path


def picture(page, locator: str, path: Path) -> np.ndarray:
    """A screenshot of ``locator`` (saved to ``path``) as an (h, w, 3) float array."""
    png = page.locator(locator).screenshot(path=str(path))
    if SHOTS is not None:
        SHOTS.mkdir(parents=True, exist_ok=True)
        (SHOTS / path.name).write_bytes(png)
    return imageio.imread(io.BytesIO(png))[..., :3].astype(float)


def settle(page, seconds: float = 1.0) -> None:
    """Let the server push the latest picture."""
    page.wait_for_timeout(int(seconds * 1000))


def wait_text(page, selector: str, pattern: str, timeout: float = 30_000) -> str:
    """Wait until the text of ``selector`` matches the regular expression ``pattern``."""
    page.wait_for_function(
        "([s, p]) => { const e = document.querySelector(s); "
        "return e && new RegExp(p).test(e.innerText || e.textContent); }",
        arg=[selector, pattern], timeout=timeout)
    return page.inner_text(selector)


def wait_value(page, selector: str, part: str, timeout: float = 30_000) -> str:
    """Wait until the input ``selector`` exists and its value contains ``part``."""
    page.wait_for_function(
        "([s, p]) => { const e = document.querySelector(s); return e && e.value.includes(p); }",
        arg=[selector, part], timeout=timeout)
    return page.input_value(selector)


def slider_value(page) -> int:
    return int(page.get_attribute("#time-slider .v-slider-thumb", "aria-valuenow"))


def n_frames(page) -> int:
    return int(page.inner_text("#time-text").split("/")[1].split()[0])


# --------------------------------------------------------------------------- data
CIRCLE = """name = "{name}"
model = "curvature_flow"
[grid]
points = 32
[time]
dt = 0.001
end = {end}
[[filament]]
shape = "circle"
radius = {radius}
perturbation = {{ mode = 3, amplitude = {amplitude} }}
[output]
every = 0.02
tube = {{ radius = 0.04, sides = 8 }}
"""


def run_circle(out: Path, name: str, radius: float = 1.0, amplitude: float = 0.0,
               end: float = 0.1) -> Path:
    """A small real run (a shrinking circle, N = 32) into ``out``."""
    import filvtk

    scene_path = out.parent / f"{out.name}.scene.toml"
    out.parent.mkdir(parents=True, exist_ok=True)
    scene_path.write_text(CIRCLE.format(name=name, radius=radius, amplitude=amplitude, end=end))
    filvtk.run(filvtk.load_scene(scene_path), out=out)
    scene_path.unlink()
    return out


def make_sweep(folder: Path, radii=(0.8, 1.2), amplitudes=(0.0, 0.05)) -> list[dict]:
    """A sweep folder as ``filvtk sweep`` writes it, over ``filament.0.radius`` x
    ``filament.0.perturbation.amplitude``: the sweep's own plan (:func:`load_sweep`) and table
    writer (:func:`write_table`), its points real runs in ``points/NNNN/`` (run here, without
    a Dask cluster); the last point is recorded unstable.  Returns the rows of sweep.csv."""
    from filvtk.output.reader import read_run
    from filvtk.sweeps.spec import load_sweep, to_toml
    from filvtk.sweeps.table import write_table

    folder.mkdir(parents=True, exist_ok=True)
    base = folder.parent / f"{folder.name}.base.toml"
    base.write_text(CIRCLE.format(name="point", radius=1.0, amplitude=0.0, end=0.1))
    spec = folder.parent / f"{folder.name}.sweep.toml"
    spec.write_text(f'name = "{folder.name}"\nbase = "{base.name}"\n[parameters]\n'
                    f'"filament.0.radius" = {list(radii)}\n'
                    f'"filament.0.perturbation.amplitude" = {list(amplitudes)}\n')
    plan = load_sweep(spec)
    rows = {}
    for point in plan.points:
        r, a = point.values.values()
        out = run_circle(folder / "points" / point.label, f"point{point.index}", r, a)
        data = read_run(out)
        unstable = point.index == len(plan.points) - 1
        rows[point.index] = {
            "point": point.index, "status": "unstable" if unstable else "done",
            "exit_code": 3 if unstable else 0, "message": "length fell" if unstable else "",
            "wall_s": 0.5, "t_end": float(data.times[-1]), "worker": "127.0.0.1:1",
            "diagnostics": {k: float(v[-1]) for k, v in data.diagnostics.items()
                            if k != "time"}}
    (folder / "sweep.toml").write_text(to_toml(plan.resolved(["-"] * len(plan.points))))
    write_table(folder, plan, rows)
    base.unlink()
    spec.unlink()
    with open(folder / "sweep.csv", newline="") as stream:
        return list(csv.DictReader(stream))
