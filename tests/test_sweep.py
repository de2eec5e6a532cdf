"""Sweeps on dask.distributed: a local cluster of two workers, failed points recorded, a worker
killed in the middle of a point (separate ``dask scheduler`` and ``dask worker`` processes),
``--resume`` after the sweep itself was killed, Ctrl-C; every point's ``state.h5`` bitwise equal
to a serial run's.  Then the physics of the example sweeps (examples/sweeps/).

Every cluster is on 127.0.0.1 with ports picked free; every process a test starts is gone when
it ends."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import EXAMPLES

import filvtk
from filvtk.cli import main
from filvtk.sweeps.shape import SHAPES
from filvtk.sweeps.spec import load_sweep, tomllib, value_text

psutil = pytest.importorskip("psutil")


@pytest.fixture(scope="module")
def distributed():
    """dask.distributed, imported when the first test needs it, not when the tests are
    collected: importing dask makes every exception picklable (tblib), which other test files
    (test_background.py) must not see."""
    return pytest.importorskip("distributed")

#: six short rod points (no contact: N = 32 is too coarse for it; a total twist of 5 passes
#: through itself unresolved at N = 32 and the link guard stops it)
TINY = f"""base = "{EXAMPLES / 'clover.toml'}"
[parameters]
"filament.0.twist.total" = [3, 4]
"physics.twisting" = [0.8, 1.0, 1.2]
[set]
"grid.points" = 32
"time.end" = 1.0
"output.every" = 0.05
"output.checkpoint_every" = 0.25
"effects.contact.enabled" = false
"""
CONTRACT = ("scene.toml", "centerline.pvd", "tube.pvd", "state.h5", "diagnostics.csv",
            "diagnostics.png", "checkpoint.h5", "point.json")
PY = [sys.executable, "-m"]


def sweep_file(folder: Path, text: str = TINY, name: str = "tiny.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(text)
    return folder / name


def state(folder: Path) -> dict:
    """Every dataset and attribute of ``state.h5``, and the text of ``diagnostics.csv``."""
    with h5py.File(folder / "state.h5", "r", locking=False) as f:
        data = {k: f[k][()] for k in f}
        data["attrs"] = dict(f.attrs)
    data["csv"] = (folder / "diagnostics.csv").read_text()
    return data


def assert_bitwise(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k
        else:
            assert a[k] == b[k], k


def rows(out: Path) -> list[dict]:
    with open(out / "sweep.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The tiny sweep's points run one after another with filvtk.run in this process."""
    tmp = tmp_path_factory.mktemp("serial")
    plan = load_sweep(sweep_file(tmp))
    ref = {}
    for p in plan.points:
        filvtk.run(filvtk.load_scene(plan.base, overrides=p.overrides), tmp / p.label,
                   progress=False)
        ref[p.index] = state(tmp / p.label)
    return ref


@pytest.fixture(scope="module")
def cluster(distributed):
    """A local cluster of two one-thread process workers for the tests that reuse one."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}) as c:
        yield c


def dask_children() -> list:
    """Worker processes (multiprocessing spawn) still running below this process."""
    return [p for p in psutil.Process().children(recursive=True)
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE
            and "spawn_main" in " ".join(p.cmdline())]


def assert_matches_serial(out: Path, serial: dict) -> None:
    for i, ref in serial.items():
        assert_bitwise(state(out / "points" / f"{i:04d}"), ref)


# --- a local cluster -----------------------------------------------------------------------------
def test_a_sweep_on_a_two_worker_local_cluster_equals_serial_runs(tmp_path, serial):
    path = sweep_file(tmp_path)
    result = filvtk.sweep(path, tmp_path / "out", workers=2, progress=False)
    out = result.out
    assert result.counts == {"done": 6, "unstable": 0, "error": 0}
    assert not dask_children()                              # the cluster is gone
    table = rows(out)
    names = serial[0]["csv"].splitlines()[0].split(",")[1:]   # the diagnostics, without time
    assert list(table[0]) == ["point", "filament.0.twist.total", "physics.twisting", "status",
                              "exit_code", "message", "wall_s", "t_end", *names, "shape",
                              "shape_aspect", "shape_flatness", "shape_crossings",
                              "shape_lobes", "worker"]
    assert [(r["filament.0.twist.total"], r["physics.twisting"]) for r in table] == [
        ("3", "0.8"), ("3", "1.0"), ("3", "1.2"), ("4", "0.8"), ("4", "1.0"), ("4", "1.2")]
    for i, row in enumerate(table):
        assert (row["status"], row["exit_code"], row["t_end"]) == ("done", "0", "1.0")
        last = serial[i]["csv"].splitlines()[-1].split(",")
        assert [float(row[n]) for n in names] == [float(v) for v in last[1:]]
        assert row["shape"] in SHAPES and int(row["shape_crossings"]) >= 0
        for name in CONTRACT:
            assert (out / "points" / f"{i:04d}" / name).is_file(), name
    pids = {row["worker"].rsplit(":", 1)[1] for row in table}
    assert len(pids) == 2 and str(os.getpid()) not in pids     # two worker processes ran them
    assert_matches_serial(out, serial)
    resolved = tomllib.loads((out / "sweep.toml").read_text())
    assert resolved["base"] == str(EXAMPLES.resolve() / "clover.toml")
    assert [p["index"] for p in resolved["point"]] == list(range(6))
    assert (out / "phase.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_local_cluster_runs_without_dasks_profiler_and_work_stealing():
    """filvtk's local cluster hands its configuration to the worker processes: no sampling
    profiler, slow ticks; its scheduler queues the points (saturation 1) and does not steal."""
    import dask

    from filvtk.sweeps.engine import connect

    def worker_config():
        return (dask.config.get("distributed.worker.profile.enabled"),
                dask.config.get("distributed.admin.tick.interval"))

    def scheduler_state(dask_scheduler):
        return "stealing" in dask_scheduler.extensions, dask_scheduler.WORKER_SATURATION

    with connect(workers=1) as client:
        assert list(client.run(worker_config).values()) == [(False, "1s")]
        assert client.run_on_scheduler(scheduler_state) == (False, 1.0)


def test_a_worker_writes_the_output_in_its_own_process(cluster, distributed):
    """A Dask worker has several threads, so the run's background writer (which forks only a
    single-threaded process) writes in the worker process instead."""
    from filvtk.output.background import background_available

    with distributed.Client(cluster) as client:
        assert set(client.run(background_available).values()) == {False}


def test_failed_points_are_recorded_and_the_sweep_goes_on(tmp_path, cluster, capsys):
    text = TINY.replace('"physics.twisting" = [0.8, 1.0, 1.2]',
                        '"time.dt" = [0.00125, 0.025, 0.00125]')
    text = text.replace("[3, 4]", "[3, 4, 4]")
    path = sweep_file(tmp_path, 'mode = "zip"\n' + text)
    out = tmp_path / "out"
    blocker = out / "points" / "0002" / "centerline" / "centerline_000003.vtp"
    (blocker / "x").mkdir(parents=True)                     # frame 3 cannot be written
    assert main(["sweep", str(path), "--out", str(out), "--scheduler",
                 cluster.scheduler_address, "--quiet"]) == 0
    done, unstable, error = rows(out)
    assert (done["status"], done["exit_code"], done["message"]) == ("done", "0", "")
    assert (unstable["status"], unstable["exit_code"]) == ("unstable", "3")
    assert unstable["message"].startswith("unstable at t = ")
    assert float(unstable["t_end"]) < float(unstable["message"].split()[4].rstrip(":"))
    assert (error["status"], error["exit_code"]) == ("error", "4")
    assert str(blocker) in error["message"] and float(error["t_end"]) == pytest.approx(0.1)
    assert capsys.readouterr().err == ""


# --- a worker killed in the middle of a point ----------------------------------------------------
@contextlib.contextmanager
def processes():
    """Start processes in their own sessions; kill whatever is left of them at the end."""
    started: list[subprocess.Popen] = []

    def start(args, quiet=False, **kw):
        p = subprocess.Popen(args, start_new_session=True, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL if quiet else subprocess.PIPE, **kw)
        started.append(p)
        return p
    try:
        yield start
    finally:
        for p in started:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=30)
            if p.stderr is not None:
                p.stderr.close()


def wait_for(condition, timeout: float = 120.0, what: str = ""):
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)
    return value


def frames(folder: Path) -> int:
    try:
        return len((folder / "diagnostics.csv").read_text().splitlines()) - 1
    except OSError:
        return 0


def test_a_worker_killed_mid_point_reruns_it_elsewhere_with_serial_results(tmp_path, serial,
                                                                          distributed):
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    sched_file = tmp_path / "scheduler.json"
    with processes() as start:
        local = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
        start([*PY, "dask", "scheduler", *local, "--port", "0", "--scheduler-file",
               str(sched_file)], quiet=True, env=env)
        for _ in range(2):
            start([*PY, "dask", "worker", *local, "--scheduler-file", str(sched_file),
                   "--nthreads", "1", "--no-nanny"], quiet=True, env=env)
        wait_for(sched_file.exists, what="the scheduler")
        address = json.loads(sched_file.read_text())["address"]
        sweep = start([*PY, "filvtk", "sweep", str(path), "--out", str(out), "--scheduler",
                       address, "--workers", "2", "--quiet"], env=env)
        with distributed.Client(address) as client:
            def busy_point():              # a worker in the middle of a point, with 2+ frames
                for worker, keys in client.processing().items():
                    for key in keys:
                        index = int(key.split("-")[-2])
                        if 2 <= frames(out / "points" / f"{index:04d}") <= 12:
                            return worker, index
            worker, index = wait_for(busy_point, what="a point in progress")
            pid = client.run(os.getpid, workers=[worker])[worker]
            os.kill(pid, signal.SIGKILL)
            assert sweep.wait(timeout=300) == 0, sweep.stderr.read().decode()
    table = rows(out)
    assert [r["status"] for r in table] == ["done"] * 6
    assert not table[index]["worker"].endswith(f":{pid}")   # run again by the other worker
    assert_matches_serial(out, serial)


# --- the sweep itself killed; Ctrl-C -------------------------------------------------------------
def test_resume_after_the_sweep_was_killed_keeps_finished_points_and_continues_the_others(
        tmp_path, serial, cluster):
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    points = out / "points"
    with processes() as start:
        sweep = start([*PY, "filvtk", "sweep", str(path), "--out", str(out), "--workers", "2"])

        def halfway_points():
            return [p.parent for p in points.glob("*/checkpoint.h5")
                    if not (p.parent / "point.json").exists() and frames(p.parent) > 6]

        def one_finished_one_halfway():
            finished = sorted(points.glob("*/point.json"))
            return finished and halfway_points() and finished

        def frozen_with_one_halfway():
            """The sweep and its workers stopped (SIGSTOP) at a moment when a point has
            finished and another is halfway (a compiled tiny point takes well under a second:
            seen running is not enough), or None (resumed: look again)."""
            procs = [psutil.Process(sweep.pid)]
            procs += procs[0].children(recursive=True)
            for proc in procs:
                with contextlib.suppress(psutil.NoSuchProcess):
                    proc.suspend()
            if one_finished_one_halfway():
                return procs
            for proc in procs:
                with contextlib.suppress(psutil.NoSuchProcess):
                    proc.resume()
            return None
        procs = wait_for(frozen_with_one_halfway, what="a point halfway")
        finished, left = one_finished_one_halfway(), halfway_points()
        for proc in procs:                      # the sweep and its workers killed at once
            with contextlib.suppress(psutil.NoSuchProcess):
                proc.kill()
        sweep.wait(timeout=30)
        wait_for(lambda: not any(c.is_running() and c.status() != "zombie" for c in procs[1:]),
                 30, "the workers to end")
    halfway = left[0]
    kept = {p.parent.name: p.read_text() for p in finished}
    first_frame = halfway / "centerline" / "centerline_000000.vtp"
    mtime = first_frame.stat().st_mtime_ns
    result = filvtk.sweep(path, out, resume=True, scheduler=cluster.scheduler_address,
                          progress=False)
    assert result.counts["done"] == 6 and result.skipped >= len(kept)
    for name, text in kept.items():
        assert (points / name / "point.json").read_text() == text      # not run again
    assert first_frame.stat().st_mtime_ns == mtime          # continued from its checkpoint
    assert_matches_serial(out, serial)


def test_ctrl_c_stops_the_sweep_and_its_cluster_cleanly(tmp_path):
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    with processes() as start:
        sweep = start([*PY, "filvtk", "sweep", str(path), "--out", str(out), "--workers", "2"])
        wait_for(lambda: any(frames(p) > 1 for p in (out / "points").glob("*")),
                 what="a point to run")
        children = psutil.Process(sweep.pid).children(recursive=True)
        os.killpg(sweep.pid, signal.SIGINT)                  # what a terminal's Ctrl-C does
        assert sweep.wait(timeout=60) == 130
        err = sweep.stderr.read().decode()
        assert err.startswith("filvtk: interrupted") and err.count("\n") == 1, err
        wait_for(lambda: not any(c.is_running() and c.status() != "zombie" for c in children),
                 30, "the workers to end")


def test_ctrl_c_while_the_cluster_starts_is_one_line_and_says_nothing_was_written(tmp_path):
    """A Ctrl-C while the sweep waits for its cluster was a traceback ("generator already
    executing": CPython's join, interrupted, returned at once) and exit 1; and the line said
    the finished points were in sweep.csv when there was no folder."""
    path = sweep_file(tmp_path)
    out = tmp_path / "out"
    with processes() as start:
        sweep = start([*PY, "filvtk", "sweep", str(path), "--out", str(out), "--workers", "2"])
        wait_for(lambda: psutil.Process(sweep.pid).children(), what="the cluster to start")
        os.killpg(sweep.pid, signal.SIGINT)
        assert sweep.wait(timeout=60) == 130
        err = sweep.stderr.read().decode()
    assert "Traceback" not in err and err.count("\n") == 1, err
    if not (out / "sweep.toml").exists():                   # the usual case: before any point
        assert err == "filvtk: interrupted before the sweep started: nothing was written\n"
    else:
        assert err.startswith("filvtk: interrupted: the sweep's cluster is closed; "), err
        assert str(out / "sweep.csv") in err if (out / "sweep.csv").exists() else \
            f"no point had finished yet: --resume continues the points in {out}" in err


# --- mistakes in the options and the folder: one line, exit 2, at once, nothing written ----------
FLOW = """name = "flow"
model = "curvature_flow"
[grid]
points = 32
[time]
dt = 0.01
end = 0.1
[[filament]]
shape = "circle"
radius = 1.0
[output]
every = 0.05
"""


def flow_sweep(folder: Path) -> Path:
    """Two tiny curvature-flow points (a fraction of a second each)."""
    (folder / "flow.toml").write_text(FLOW)
    text = 'base = "flow.toml"\n[parameters]\n"filament.0.radius" = [1.0, 2.0]\n'
    return sweep_file(folder, text, "flow_sweep.toml")


def filvtk_cli(*args, timeout: float = 120):
    """``filvtk ARGS`` in a subprocess: its result and its wall time."""
    start = time.monotonic()
    res = subprocess.run([*PY, "filvtk", *map(str, args)], capture_output=True, text=True,
                         timeout=timeout, stdin=subprocess.DEVNULL)
    return res, time.monotonic() - start


def assert_one_line_exit_2(res, *words) -> None:
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith("filvtk: error: ")
    for word in words:
        assert word in res.stderr


@pytest.mark.parametrize("address", ["notanaddress", "tcp://127.0.0.1", "tcp://host:port",
                                     "foo://127.0.0.1:8786", "inproc://scheduler",
                                     "tcp://127.0.0.1:99999", ""])
def test_a_malformed_scheduler_address_is_refused_at_once(tmp_path, address):
    path = flow_sweep(tmp_path)
    res, wall = filvtk_cli("sweep", path, "--out", tmp_path / "out", "--scheduler", address,
                           "--quiet")
    assert_one_line_exit_2(res, f"--scheduler = {address!r}", "allowed: tcp://HOST:PORT")
    assert wall < 15 and not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_one_line_and_writes_nothing(tmp_path, capsys, monkeypatch,
                                                                  distributed):
    from filvtk.sweeps import engine

    monkeypatch.setattr(engine, "CONNECT_TIMEOUT", 1.0)
    out = tmp_path / "out"
    assert main(["sweep", str(flow_sweep(tmp_path)), "--out", str(out), "--scheduler",
                 "tcp://127.0.0.1:1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "--scheduler = 'tcp://127.0.0.1:1': cannot reach the Dask scheduler" in err
    assert not out.exists()                   # a second try into the same --out needs no flag


def test_an_absurd_number_of_local_workers_is_refused_at_once(tmp_path):
    res, wall = filvtk_cli("sweep", flow_sweep(tmp_path), "--out", tmp_path / "out",
                           "--workers", 100000, "--quiet", timeout=60)
    assert_one_line_exit_2(res, "--workers = 100000", "allowed 1 .. ")
    assert wall < 15 and not (tmp_path / "out").exists()


@pytest.mark.parametrize("workers", ["2", 1.5, True])
def test_workers_from_python_must_be_a_whole_number(tmp_path, workers):
    """filvtk.sweep(workers='2') was "'<' not supported", 1.5 a failure inside Dask."""
    with pytest.raises(filvtk.SceneError, match="--workers = .*: must be a whole number"):
        filvtk.sweep(flow_sweep(tmp_path), tmp_path / "out", workers=workers, progress=False)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("workers,cores,warned", [(None, 8, False), (6, 2, True)])
def test_no_more_local_workers_start_than_there_are_points(tmp_path, monkeypatch, distributed,
                                                           workers, cores, warned):
    import warnings

    from filvtk.sweeps import engine

    started = []

    def local_cluster(*args, n_workers, **kw):
        started.append(n_workers)
        return cluster_class(*args, n_workers=n_workers, **kw)
    cluster_class = distributed.LocalCluster
    monkeypatch.setattr(distributed, "LocalCluster", local_cluster)
    monkeypatch.setattr(engine, "default_workers", lambda: cores)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = filvtk.sweep(flow_sweep(tmp_path), tmp_path / "out", workers=workers,
                              progress=False)
    assert result.counts["done"] == 2 and started == [2]
    said = [str(w.message) for w in caught if "--workers" in str(w.message)]
    assert said == (["--workers = 6: the sweep has 2 points: 2 workers started, one per point"]
                    if warned else [])

def test_a_sweep_into_a_run_folder_is_refused_and_the_run_kept(tmp_path):
    (tmp_path / "flow.toml").write_text(FLOW)
    out = tmp_path / "run"
    res, _ = filvtk_cli("run", tmp_path / "flow.toml", "--out", out, "--quiet")
    assert res.returncode == 0, res.stderr
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    for again in ([], ["--overwrite"]):
        res, _ = filvtk_cli("sweep", flow_sweep(tmp_path), "--out", out, "--quiet", *again)
        assert_one_line_exit_2(res, f"--out = '{out}'", "holds a run", "another --out")
        assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before

# --- the example sweeps' physics -----------------------------------------------------------------
def variant(tmp_path: Path, name: str, parameters: dict, **overrides) -> Path:
    """examples/sweeps/NAME.toml's base and [set] (with ``overrides``) over other points (zip)."""
    example = EXAMPLES / "sweeps" / f"{name}.toml"
    raw = tomllib.loads(example.read_text())
    fixed = {**raw.get("set", {}), **overrides}
    lines = [f'base = "{(example.parent / raw["base"]).resolve()}"', 'mode = "zip"',
             "[parameters]", *(f'"{k}" = {value_text(v)}' for k, v in parameters.items()),
             "[set]", *(f'"{k}" = {value_text(v)}' for k, v in fixed.items())]
    return sweep_file(tmp_path, "\n".join(lines) + "\n", f"{name}.toml")


def test_michell_rings_well_below_the_threshold_stay_planar_and_well_above_writhe(
        tmp_path, cluster):
    twist, ratio = [1, 2, 4, 3], [0.6, 0.6, 1.0, 1.4]           # C/A, with A = 1
    above = [t / (np.sqrt(3) / c) for t, c in zip(twist, ratio, strict=True)]  # Tw / Tw_c
    assert above[0] < 0.4 and above[1] < 0.7 and min(above[2:]) > 2.3
    path = variant(tmp_path, "michell", {"filament.0.twist.total": twist,
                                         "physics.twisting": ratio},
                   **{"grid.points": 64, "time.end": 6.0})
    result = filvtk.sweep(path, tmp_path / "out", scheduler=cluster.scheduler_address,
                          progress=False)
    below1, below2, above1, above2 = result.rows
    for row in (below1, below2):             # the 0.01 perturbation has decayed
        assert row["shape"] == "circle" and abs(row["writhe"]) < 1e-4
        assert row["shape_flatness"] < 0.005
    for row in (above1, above2):
        assert row["shape"] != "circle" and row["writhe"] > 0.3
        assert row["shape_flatness"] > 0.1


@pytest.mark.slow
def test_supercoil_localized_twist_makes_the_clover_and_sine_twist_the_plectoneme(
        tmp_path, cluster):
    path = variant(tmp_path, "supercoil", {"filament.0.twist.profile": ["localized", "sine"],
                                           "filament.0.twist.total": [5, 5]})
    clover, plectoneme = filvtk.sweep(path, tmp_path / "out", progress=False,
                                      scheduler=cluster.scheduler_address).rows
    assert (clover["shape"], plectoneme["shape"]) == ("clover", "plectoneme")
    assert clover["writhe"] == pytest.approx(2.66, abs=0.03)          # examples/clover.toml
    assert plectoneme["writhe"] == pytest.approx(2.87, abs=0.03)      # examples/plectoneme.toml
    assert (clover["shape_crossings"], clover["shape_lobes"]) == (3, 3)
    assert plectoneme["shape_aspect"] < 0.3 < clover["shape_aspect"]


def test_a_vortex_pair_collapses_later_the_further_apart_it_starts(tmp_path, cluster):
    d = [0.8, 1.0, 1.2]
    path = variant(tmp_path, "vortex_pair", {"filament.0.center": [[-x / 2, 0.0, 0.0] for x in d],
                                             "filament.1.center": [[x / 2, 0.0, 0.0] for x in d]},
                   **{"grid.points": 256, "output.every": 0.05})
    result = filvtk.sweep(path, tmp_path / "out", scheduler=cluster.scheduler_address,
                          progress=False)
    assert all(r["status"] == "done" and "collapsed" in r["message"] for r in result.rows)
    t = [r["t_end"] for r in result.rows]
    assert t[0] < t[1] < t[2]
    assert t[1] == pytest.approx(0.78, abs=0.015)      # the thesis's pair (thesis: 0.79)
