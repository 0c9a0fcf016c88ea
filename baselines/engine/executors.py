"""Where the tasks of a run execute: a plain loop, a process pool, or a Ray cluster.

    ex = make_executor("ray", address="10.0.0.5:6379")   # or "local" (default), "process"
    records = ex.map(run_chunk, payloads, desc="suite")  # the order of ``payloads``
    ex.close()

Every executor maps a module-level function over picklable payloads (suite-episode dicts,
controller names, argument lists: data, never environment objects) and returns the results
in the order of the payloads, whatever order the workers finish in.  A task's result does
not depend on where it ran: the payload carries everything it needs (its episodes with
their noise seeds, its seed for anything random), so ``local``, ``process`` and ``ray``
give the same bits (tests/baselines/test_executors.py).

* ``local``: a loop in this process (imports nothing beyond tqdm).
* ``process``: a ``concurrent.futures`` pool of spawned processes on this machine, for
  users without Ray.  Each worker runs the warm-up once when it starts (``warmup``: numba
  loads the compiled kernels from its on-disk cache once per worker, not once per task).
  A worker that dies (killed, out of memory) breaks the pool; the pool is rebuilt and
  every unfinished task is submitted again, up to ``retries`` times per task.
* ``ray``: long-lived Ray actors, one per worker CPU, each warmed once; ``address`` (or
  ``RAY_ADDRESS``) joins a running cluster, none starts a local one.  An actor whose
  process dies is restarted by Ray and its task retried (``max_restarts`` /
  ``max_task_retries``).  An address that cannot be reached fails within
  ``CONNECT_TIMEOUT_S`` with an error naming it.  ``ray`` is imported only here.

Each ``map`` measures, per task, the round trip seen by the driver minus the worker's own
compute time (pickling, scheduling, transfer: the executor's overhead) and prints it with
the progress bar's description when one is given (:class:`MapStats`).
"""

from __future__ import annotations

import importlib
import os
import socket
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from tqdm import tqdm

EXECUTORS = ("local", "process", "ray")
WARMUP = "baselines.engine.warm:kernels"
"""The default warm-up, resolved by name in each worker (as an entry point: the workers
import it, the driver need not)."""
RETRIES = 3
"""chosen: times a task is run again after its worker died (a task that kills every
worker it runs on fails the run after 1 + RETRIES attempts instead of looping)."""
CONNECT_TIMEOUT_S = 10.0
"""chosen: seconds to reach a Ray cluster's address before giving up (a head node on a
LAN answers in milliseconds; ten seconds covers a slow VPN)."""
THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
               "NUMBA_NUM_THREADS")
"""Set to the worker's thread count before a worker imports numba/numpy/torch: one
worker per core, one thread per worker (no oversubscription)."""


class Executor(Protocol):
    """What the engine and the experiment commands call."""

    name: str
    workers: int
    stats: MapStats | None

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any],
            desc: str | bool | None = None) -> list[Any]:
        """``[fn(x) for x in items]``, in that order (``desc``: a progress bar)."""
        ...

    def close(self) -> None:
        """Release the workers (the executor cannot map afterwards)."""
        ...

    def __enter__(self) -> Executor:
        ...

    def __exit__(self, *exc: object) -> None:
        ...


@dataclass
class MapStats:
    """Timing of one ``map``: ``overhead_s`` sums, over tasks, the driver's round trip
    minus the worker's compute time."""

    executor: str
    workers: int
    tasks: int = 0
    wall_s: float = 0.0
    compute_s: float = 0.0
    overhead_s: float = 0.0
    resubmitted: int = 0
    pids: set[int] = field(default_factory=set)

    @property
    def overhead_per_task_s(self) -> float:
        return self.overhead_s / max(self.tasks, 1)

    def add(self, compute_s: float, pid: int, sent: float) -> None:
        """One task done: its compute seconds, the process that ran it, and when the driver
        sent it (``time.perf_counter()``; the round trip runs to now)."""
        self.tasks += 1
        self.compute_s += compute_s
        self.overhead_s += time.perf_counter() - sent - compute_s
        self.pids.add(pid)

    def finish(self, t0: float, desc: str | bool | None) -> MapStats:
        """The map's wall time since ``t0``; its summary on stderr when the map has a
        ``desc``."""
        self.wall_s = time.perf_counter() - t0
        if desc:
            print(f"{desc}: {self.summary()}", file=sys.stderr, flush=True)
        return self

    def summary(self) -> str:
        mean = self.compute_s / max(self.tasks, 1)
        again = f", {self.resubmitted} resubmitted after a worker died" if self.resubmitted \
            else ""
        return (f"{self.executor}: {self.tasks} tasks on {self.workers} worker(s) "
                f"({len(self.pids)} process(es)) in {self.wall_s:.2f} s; per task "
                f"{mean:.3f} s of compute, {self.overhead_per_task_s * 1e3:.2f} ms of "
                f"overhead{again}")


def timed_call(fn: Callable[[Any], Any], item: Any) -> tuple[Any, float, int]:
    """(fn(item), its compute seconds, the process id): what every worker returns."""
    t0 = time.perf_counter()
    out = fn(item)
    return out, time.perf_counter() - t0, os.getpid()


def resolve(spec: str | Callable[[], Any] | None) -> Callable[[], Any] | None:
    """A warm-up given as ``"module:function"`` (or a callable, or None)."""
    if spec is None or callable(spec):
        return spec
    mod, _, name = spec.partition(":")
    return getattr(importlib.import_module(mod), name)


def worker_init(warmup: str | Callable[[], Any] | None, threads: int) -> None:
    """Run once in every worker: pin the thread counts, then warm (numba's cache)."""
    numba = sys.modules.get("numba")
    for var in THREAD_VARS:
        if not (numba is not None and var == "NUMBA_NUM_THREADS"):
            os.environ[var] = str(threads)
    if numba is not None:
        # imported already (by the main module a spawned worker re-imports): numba
        # refuses a new NUMBA_NUM_THREADS once its pool exists, so set the live count
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    fn = resolve(warmup)
    if fn is not None:
        fn()


def cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _bar(total: int, desc: str | bool | None) -> tqdm:
    """The progress bar of a map (none for ``desc`` None or False, as the engine passes)."""
    return tqdm(total=total, desc=desc or None, unit="task", disable=not desc, leave=False)


class LocalExecutor:
    """A loop in this process (the default; nothing new imported)."""

    name = "local"

    def __init__(self) -> None:
        self.workers = 1
        self.stats: MapStats | None = None

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any],
            desc: str | bool | None = None) -> list[Any]:
        items = list(items)
        st = MapStats(self.name, 1)
        t0 = time.perf_counter()
        out = []
        with _bar(len(items), desc) as bar:
            for it in items:
                ts = time.perf_counter()
                res, comp, pid = timed_call(fn, it)
                out.append(res)
                st.add(comp, pid, ts)
                bar.update()
        self.stats = st.finish(t0, desc)
        return out

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ProcessExecutor:
    """A pool of spawned worker processes on this machine, warmed once each; a pool broken
    by a dying worker is rebuilt and its unfinished tasks run again."""

    name = "process"

    def __init__(self, workers: int | None = None, warmup: str | Callable | None = WARMUP,
                 retries: int = RETRIES, threads: int = 1) -> None:
        import multiprocessing

        self.workers = int(workers or cpus())
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.warmup, self.retries, self.threads = warmup, int(retries), int(threads)
        # spawn: a fresh interpreter per worker (no forked numba/torch thread state;
        # the same on Linux, macOS and Windows)
        self._ctx = multiprocessing.get_context("spawn")
        self._pool: Any = self._new_pool()
        self.stats: MapStats | None = None
        # start and warm the workers now, not inside the first tasks' round trips (one
        # no-op per worker: each submit to a pool without an idle worker spawns one)
        for fut in [self._pool.submit(os.getpid) for _ in range(self.workers)]:
            fut.result()

    def _new_pool(self) -> Any:
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(self.workers, mp_context=self._ctx, initializer=worker_init,
                                   initargs=(self.warmup, self.threads))

    def _drop_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any],
            desc: str | bool | None = None) -> list[Any]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        items = list(items)
        n = len(items)
        out: list[Any] = [None] * n
        tries = [0] * n
        todo = deque(range(n))
        inflight: dict[Any, tuple[int, float]] = {}
        st = MapStats(self.name, self.workers)
        t0 = time.perf_counter()
        with _bar(n, desc) as bar:
            while todo or inflight:
                broken = False
                try:
                    if self._pool is None:
                        self._pool = self._new_pool()
                    # at most one task per worker in flight: the round trip is then the
                    # task's own, and a broken pool loses at most `workers` tasks
                    while todo and len(inflight) < self.workers:
                        fut = self._pool.submit(timed_call, fn, items[todo[0]])
                        i = todo.popleft()  # only once submitted: a refused one stays
                        tries[i] += 1
                        inflight[fut] = (i, time.perf_counter())
                except BrokenProcessPool:
                    broken = True
                finished = wait(inflight, return_when=FIRST_COMPLETED)[0] if not broken \
                    else set()
                for fut in finished:
                    if isinstance(fut.exception(), BrokenProcessPool):
                        broken = True
                        continue
                    i, ts = inflight.pop(fut)
                    res, comp, pid = fut.result()  # a task's own error propagates
                    out[i] = res
                    st.add(comp, pid, ts)
                    bar.update()
                if broken:
                    self._requeue(inflight, tries, todo, st)
        self.stats = st.finish(t0, desc)
        return out

    def _requeue(self, inflight: dict[Any, tuple[int, float]], tries: list[int],
                 todo: deque[int], st: MapStats) -> None:
        """A worker died: a new pool, and every unfinished task goes back to the queue."""
        self._drop_pool()
        lost = sorted(i for i, _ in inflight.values())
        inflight.clear()
        over = [i for i in lost if tries[i] > self.retries]
        if over:
            raise RuntimeError(f"process executor: task(s) {over} ran {1 + self.retries} "
                               "times and a worker died every time")
        print(f"process executor: a worker died; resubmitting task(s) {lost}",
              file=sys.stderr, flush=True)
        st.resubmitted += len(lost)
        todo.extendleft(reversed(lost))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ActorBody:
    """The Ray actor of :class:`RayExecutor` (wrapped by ``ray.remote`` there): warmed once
    at construction, then runs task after task in the same process."""

    def __init__(self, warmup: str | Callable | None, threads: int) -> None:
        worker_init(warmup, threads)

    def pid(self) -> int:
        return os.getpid()

    def call(self, fn: Callable[[Any], Any], item: Any) -> tuple[Any, float, int]:
        return timed_call(fn, item)


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise ConnectionError naming ``address`` unless a TCP connection to its host:port
    opens within ``timeout`` s (``auto``/``local`` are Ray's own lookups: not checked)."""
    if address in ("auto", "local"):
        return
    hostport = address.split("://", 1)[-1].rstrip("/")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"Ray address must be host:port (or ray://host:port, auto), got "
                         f"{address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise ConnectionError(
            f"cannot reach the Ray cluster at {address!r} within {timeout:g} s ({exc}); is "
            "`ray start --head` running there and the port open? (address from "
            "--ray-address or RAY_ADDRESS)") from None


class RayExecutor:
    """Long-lived Ray actors (one CPU each, warmed once) on a cluster or a local Ray."""

    name = "ray"

    def __init__(self, address: str | None = None, workers: int | None = None,
                 warmup: str | Callable | None = WARMUP, retries: int = RETRIES,
                 threads: int = 1, connect_timeout: float = CONNECT_TIMEOUT_S) -> None:
        self.address = address or os.environ.get("RAY_ADDRESS") or None
        if self.address is not None:
            check_reachable(self.address, connect_timeout)
        import ray

        self._ray = ray
        self._owns = False
        self._tmp: str | None = None
        if not ray.is_initialized():
            self._init(workers)
        n = int(workers or ray.cluster_resources().get("CPU", 1))
        if n < 1:
            raise ValueError(f"workers must be >= 1, got {n}")
        self.workers = n
        actor = ray.remote(num_cpus=1, max_restarts=retries,
                           max_task_retries=retries)(ActorBody)
        self._actors = [actor.remote(warmup, threads) for _ in range(n)]
        self.pids = ray.get([a.pid.remote() for a in self._actors])  # warmed, all alive
        self.stats: MapStats | None = None

    def _init(self, workers: int | None) -> None:
        ray = self._ray
        kw: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True,
                              "configure_logging": False}
        if self.address is None:
            # address="local": a new Ray of our own, never another user's cluster on
            # this machine (ray.init() would join the latest one it finds)
            # short (Ray's socket paths must stay under 108 bytes): /tmp, not $TMPDIR
            self._tmp = tempfile.mkdtemp(prefix="sftc-ray-",
                                         dir="/tmp" if os.path.isdir("/tmp") else None)
            ray.init(address="local", num_cpus=workers or cpus(), _temp_dir=self._tmp, **kw)
        else:
            try:
                ray.init(address=self.address, **kw)
            except Exception as exc:
                raise ConnectionError(
                    f"cannot join the Ray cluster at {self.address!r}: {exc} (a cluster "
                    "started with token auth needs RAY_AUTH_TOKEN_PATH set for this "
                    "driver too)") from exc
        self._owns = True

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any],
            desc: str | bool | None = None) -> list[Any]:
        ray = self._ray
        items = list(items)
        out: list[Any] = [None] * len(items)
        todo = deque(range(len(items)))
        idle = deque(self._actors)
        inflight: dict[Any, tuple[int, Any, float]] = {}
        st = MapStats(self.name, self.workers)
        t0 = time.perf_counter()
        fn_ref = ray.put(fn)  # one copy of the function in the object store
        with _bar(len(items), desc) as bar:
            while todo or inflight:
                while todo and idle:  # one task per actor in flight (see MapStats)
                    i, a = todo.popleft(), idle.popleft()
                    inflight[a.call.remote(fn_ref, items[i])] = (i, a, time.perf_counter())
                ready, _ = ray.wait(list(inflight), num_returns=1)
                for ref in ready:
                    i, a, ts = inflight.pop(ref)
                    res, comp, pid = ray.get(ref)  # a task's own error propagates
                    out[i] = res
                    st.add(comp, pid, ts)
                    idle.append(a)
                    bar.update()
        self.stats = st.finish(t0, desc)
        return out

    def close(self) -> None:
        ray = self._ray
        for a in getattr(self, "_actors", []):
            ray.kill(a)
        self._actors = []
        if self._owns and ray.is_initialized():
            ray.shutdown()
        if self._tmp is not None:
            import shutil

            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_executor(name: str = "local", address: str | None = None,
                  workers: int | None = None, warmup: str | Callable | None = WARMUP,
                  retries: int = RETRIES) -> Executor:
    """The executor ``name`` (:data:`EXECUTORS`); ``address`` only for ``ray``.

    :param workers: processes / actors (default: this machine's CPUs; for a Ray
        cluster, its CPUs).
    :param warmup: run once per worker before its first task (``"module:function"``).
    :raises ValueError: an unknown name, or an address for a non-Ray executor.
    :raises ConnectionError: ``ray`` with an address that cannot be reached.
    """
    if name not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}, got {name!r}")
    if address is not None and name != "ray":
        raise ValueError(f"--ray-address is for the ray executor, not {name!r}")
    if name == "local":
        return LocalExecutor()
    if name == "process":
        return ProcessExecutor(workers, warmup, retries)
    return RayExecutor(address, workers, warmup, retries)


def add_arguments(ap: Any, default: str = "local") -> None:
    """``--executor``, ``--ray-address``, ``--workers`` on an argparse parser."""
    ap.add_argument("--executor", choices=EXECUTORS, default=default,
                    help="where tasks run: this process, a process pool, or Ray")
    ap.add_argument("--ray-address", default=None, metavar="HOST:PORT",
                    help="a running Ray cluster (None: $RAY_ADDRESS, else a local Ray)")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes / Ray actors (None: the CPUs)")


__all__ = ["EXECUTORS", "Executor", "LocalExecutor", "MapStats", "ProcessExecutor",
           "RayExecutor", "add_arguments", "check_reachable", "make_executor", "worker_init"]
