"""The engine of a sweep: dask.distributed, a local cluster by default.

:func:`connect` gives a ``distributed.Client``: to a new ``LocalCluster`` of process workers
with one thread each (as many as there are cores, or ``workers``; on 127.0.0.1, ports picked
free, no dashboard), or to a running scheduler at ``scheduler`` (``dask scheduler`` + ``dask
worker``, dask-jobqueue, Kubernetes: anything with a ``tcp://HOST:PORT``), waiting for
``workers`` of them (default 1) to be connected.  :func:`execute` submits one task per point
(:func:`.point.run_point`), hands each finished row to a callback, and shows a progress bar over
the points (done / running / failed, ETA).

Robustness is Dask's: a worker that dies (killed, out of memory, its machine gone) takes its
task with it, and the scheduler runs the task again on another worker, where the point continues
from its checkpoint (:mod:`.point`); after ``distributed.scheduler.allowed-failures`` (3) such
deaths the point is recorded as an error.  Ctrl-C cancels the tasks and closes the client and
the local cluster, whose worker processes end (their points stay resumable).  The workers of a
local cluster are started with SIGINT blocked: the Ctrl-C of a terminal, which reaches the whole
process group, stops them only through the cluster, never in the middle of a write.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import secrets
import signal
import sys
import threading
import time
import warnings

from ..errors import SceneError
from .point import PointTask, run_point

__all__ = ["INSTALL", "MissingDask", "require_dask", "default_workers", "worker_count",
           "check_scheduler", "connect", "Connecting", "execute"]

#: what to install for ``filvtk sweep``
INSTALL = "pip install 'filvtk[sweep]' (or: pip install 'dask[distributed]')"

#: seconds to wait for a scheduler to answer, and for ``workers`` workers to connect to it
CONNECT_TIMEOUT, WORKERS_TIMEOUT = 20.0, 120.0

#: local workers per core at most.  A point keeps a core busy and a worker runs one point at a
#: time, so workers beyond the cores only share them, and each costs a process's start (on 2
#: cores 16 workers took 27 s where 4 took 9 s); a few per core is still a choice someone may
#: make (points that wait on a slow disk), 100000 is a typo that would fork until the machine
#: gives out.  More workers than that are a cluster's (``--scheduler``).
WORKERS_PER_CORE = 4

#: the addresses of a running scheduler: the schemes of distributed.comm that reach another
#: process, with a host and a port (inproc:// is within one process, distributed has dropped
#: ucx://; a plugin's scheme passes when its backend parses HOST:PORT)
ADDRESSES = "tcp://HOST:PORT (HOST:PORT is tcp), tls://HOST:PORT, ws://HOST:PORT or wss://HOST:PORT"

#: seconds between two looks at the scheduler for the progress bar's running count
POLL = 0.25

#: the Dask configuration of a local cluster (its scheduler and, through the nannies, its
#: workers).  One task per worker thread at a time: a queued point waits at the scheduler,
#: where any worker that frees up takes it, not behind a running one (so no work stealing
#: either).  Points are long and few, so the rest is Dask's own bookkeeping, which costs the
#: points their CPU: the workers' sampling profiler (a stack walk of every thread each 10 ms),
#: the event loops' 20 ms ticks and the 0.5 s resource reports.  Without them the 8 points
#: of examples/sweeps/supercoil.toml take 4 % less CPU and wall time (docs/sweeps.md).
LOCAL_CONFIG = {
    "distributed.scheduler.worker-saturation": 1.0,
    "distributed.scheduler.work-stealing": False,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}


class MissingDask(ImportError):
    """dask.distributed is not installed (``str(err)`` says what to install)."""


def require_dask():
    """The ``distributed`` module, or :class:`MissingDask`."""
    try:
        import distributed
    except ImportError as err:
        raise MissingDask(f"filvtk sweep needs dask.distributed, which is not installed: "
                          f"{INSTALL}") from err
    return distributed


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def worker_count(workers: int | None, scheduler: str | None, points: int) -> int:
    """The workers a sweep of ``points`` points starts (a local cluster) or waits for (a
    running ``scheduler``): ``workers`` (None: one per core, or 1 with a scheduler), but never
    more than one per point, since the others would have nothing to do.  A ``workers`` asked
    for and cut down on a local cluster is said in a warning.

    Raises
    ------
    SceneError
        ``key="--workers"``: below 1, or on a local cluster more than :data:`WORKERS_PER_CORE`
        per core.
    """
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise SceneError("must be a whole number of workers", key="--workers", value=workers)
    if workers is not None and workers < 1:
        raise SceneError("must be at least 1", key="--workers", value=workers)
    if scheduler is not None:
        return min(workers or 1, points)
    cores = default_workers()
    if workers is not None and workers > WORKERS_PER_CORE * cores:
        raise SceneError(f"more local worker processes than this machine can use: allowed 1 .. "
                         f"{WORKERS_PER_CORE * cores} ({WORKERS_PER_CORE} per core, {cores} "
                         "cores; the default is one per core); more need a running cluster "
                         "(--scheduler)", key="--workers", value=workers)
    if workers is not None and workers > points:
        warnings.warn(f"--workers = {workers}: the sweep has {points} points: {points} workers "
                      "started, one per point", stacklevel=3)
    return min(workers or cores, points)


def check_scheduler(address: str) -> str:
    """``address`` when distributed parses it as a scheduler's (scheme, host, port), without
    connecting; else a SceneError (``key="--scheduler"``) saying the forms allowed.

    The parsing is distributed's own (``distributed.comm.get_address_host_port``: the scheme,
    tcp when there is none, and its backend's ``HOST:PORT``); a malformed address would
    otherwise fail only inside the client's connection attempts.  ``tls://`` also needs Dask's
    TLS configuration (without it the client fails, and hangs 40 s closing).
    """
    require_dask()
    import dask
    from distributed import Security
    from distributed.comm import get_address_host_port, parse_address

    try:
        port = get_address_host_port(address)[1]
        if not 1 <= port <= 65535:
            raise ValueError(f"port {port} is not 1 .. 65535")
        if (parse_address(address)[0] == "tls"
                and not dask.config.get("distributed.client.security-loader")
                and Security().get_connection_args("client")["ssl_context"] is None):
            raise ValueError("tls:// needs Dask's TLS configuration: distributed.comm.tls.ca-file, "
                             "distributed.comm.tls.client.cert and .key")
    except (ValueError, TypeError, OSError) as err:   # no port, an unknown scheme, ...
        raise SceneError(f"not the address of a Dask scheduler ({err}); allowed: {ADDRESSES}",
                         key="--scheduler", value=address) from None
    return address


@contextlib.contextmanager
def _sigint_blocked():
    """Block SIGINT in this thread for the block (a Ctrl-C meanwhile arrives at its end).

    Threads and processes started meanwhile keep the mask: the event loop thread of a local
    cluster, and the worker processes it spawns (now and on a restart), never get a SIGINT.
    multiprocessing's resource tracker is started first: starting it unblocks SIGINT in the
    thread that does so (which would otherwise be the cluster's event loop thread).
    """
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def connect(scheduler: str | None = None, workers: int | None = None):
    """Yield a ``distributed.Client`` (closed, with its local cluster, at the end).

    Parameters
    ----------
    scheduler : ``tcp://HOST:PORT`` of a running scheduler; None: a new local cluster
    workers : local cluster: its number of worker processes (default: the cores);
        a running scheduler: how many workers to wait for before submitting (default 1)

    Raises
    ------
    SceneError
        ``key="--scheduler"`` when the address is malformed (:func:`check_scheduler`), the
        scheduler cannot be reached or no worker comes, ``key="--workers"`` for a number below 1.
    """
    distributed = require_dask()
    import dask

    if workers is not None and workers < 1:
        raise SceneError("must be at least 1", key="--workers", value=workers)
    cluster = client = None
    if scheduler is not None:
        check_scheduler(scheduler)
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, asyncio.TimeoutError) as err:   # distinct before 3.11
            raise SceneError(f"cannot reach the Dask scheduler ({err})", key="--scheduler",
                             value=scheduler) from None
        try:
            client.wait_for_workers(workers or 1, timeout=WORKERS_TIMEOUT)
        except (OSError, TimeoutError, asyncio.TimeoutError):
            client.close()
            raise SceneError(f"fewer than {workers or 1} worker(s) connected within "
                             f"{WORKERS_TIMEOUT:g} s", key="--scheduler", value=scheduler) from None
    try:
        if client is None:
            with _sigint_blocked(), dask.config.set(LOCAL_CONFIG):
                cluster = distributed.LocalCluster(
                    n_workers=workers or default_workers(), threads_per_worker=1,
                    processes=True, host="127.0.0.1", dashboard_address=None,
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},  # its HTTP server
                    silence_logs=logging.ERROR, preload=["filvtk.sweeps.point"])
                client = distributed.Client(cluster, set_as_default=False)
        yield client
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


class Connecting:
    """:func:`connect` in a background thread, started at once, so that a local cluster starts
    (and its workers import what they need) while this thread validates the points.

    ``with Connecting(scheduler, workers) as connecting: ... connecting.client()`` waits for
    the client (raising what connecting raised); leaving the block waits for the connection
    and closes it.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        self._context = connect(scheduler, workers)
        self._client = self._error = None
        # set when connecting is over: not Thread.join, which a Ctrl-C during it can leave
        # returning at once while the thread still connects (CPython 3.11)
        self._connected = threading.Event()
        self._thread = threading.Thread(target=self._enter, name="filvtk-sweep-connect",
                                        daemon=True)
        self._thread.start()

    def _enter(self) -> None:
        try:
            self._client = self._context.__enter__()
        except BaseException as err:      # noqa: B036 (raised in the caller's thread)
            self._error = err
        finally:
            self._connected.set()

    def client(self):
        """The connected client (waits for it)."""
        self._connected.wait()
        if self._error is not None:
            raise self._error
        return self._client

    def __enter__(self) -> Connecting:
        return self

    def __exit__(self, *exc) -> None:
        self._connected.wait()
        if self._error is None:
            self._context.__exit__(None, None, None)


def _running(client, keys: set[str]) -> int:
    """How many of ``keys`` a worker thread is on (at most one per thread)."""
    try:
        processing, threads = client.processing(), client.nthreads()
    except Exception:                     # the scheduler is away for a moment
        return 0
    return sum(min(sum(k in keys for k in ks), threads.get(w, 1)) for w, ks in processing.items())


def _failed_row(task: PointTask, future) -> dict:
    """The row of a point whose task did not return: its worker died too often, or the task
    was lost or cancelled."""
    try:
        exc = future.exception()
        message = f"{type(exc).__name__}: {exc}"
    except Exception as err:              # cancelled, or the scheduler forgot it
        message = f"{type(err).__name__}: {err}"
    return {"point": task.index, "status": "error", "exit_code": 1, "message": message,
            "wall_s": float("nan"), "t_end": float("nan"), "diagnostics": {}}


class _Bar:
    """A tqdm bar over the points with the running and failed counts (or nothing)."""

    def __init__(self, name: str, total: int, initial: int, failed: int, show: bool):
        self.failed, self.running = failed, 0
        self.bar = None
        if show:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=name, unit="point",
                            file=sys.stderr, dynamic_ncols=True, smoothing=0.1)
            self._postfix()

    def _postfix(self) -> None:
        self.bar.set_postfix_str(f"running {self.running}, failed {self.failed}", refresh=True)

    def update(self, done: int = 0, failed: int = 0, running: int | None = None) -> None:
        self.failed += failed
        if running is not None:
            self.running = running
        if self.bar is not None:
            self.bar.update(done)
            self._postfix()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def execute(client, tasks: list[PointTask], on_row, name: str = "sweep",
            progress: bool = False, initial: int = 0, failed: int = 0) -> None:
    """Run ``tasks`` on ``client``'s workers; call ``on_row(row)`` as each point finishes.

    ``initial`` and ``failed``: points (and failed ones among them) already finished, for the
    progress bar.  Ctrl-C (KeyboardInterrupt) cancels what is not finished and is re-raised.
    """
    distributed = require_dask()
    token = secrets.token_hex(4)
    futures = {client.submit(run_point, t, key=f"filvtk-{name}-{t.index:04d}-{token}",
                             pure=False): t for t in tasks}
    keys = {f.key for f in futures}
    bar = _Bar(name, initial + len(tasks), initial, failed, progress)
    done = distributed.as_completed(list(futures), loop=client.loop)
    last_poll = 0.0
    try:
        while not done.is_empty():
            for future in done.next_batch(block=False) if done.has_ready() else []:
                task = futures[future]
                try:
                    row = future.result() if future.status == "finished" \
                        else _failed_row(task, future)
                except Exception:                 # the result was lost on the way
                    row = _failed_row(task, future)
                keys.discard(future.key)
                on_row(row)
                bar.update(done=1, failed=int(row["status"] != "done"))
            if progress and time.monotonic() - last_poll > 4 * POLL:
                last_poll = time.monotonic()
                bar.update(running=_running(client, keys))
            time.sleep(POLL)
        bar.update(running=0)
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(list(futures), force=True)
        raise
    finally:
        bar.close()
