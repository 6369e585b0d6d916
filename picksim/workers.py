"""Worker pools for scenes and episodes: one ordered map, by local processes or on Ray.

A worker keeps its state (a PyBullet client, a loaded model) in a module-level dict that
an initializer fills once; results come back in task order, so what a run writes does
not depend on how many workers made it, nor on the backend. Ray is imported only when
`--backend ray` asks for it (the optional extra `picksim[ray]`).
"""

from __future__ import annotations

import ctypes
import importlib.util
import itertools
import multiprocessing
import os
import signal
import socket
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from picksim.errors import UsageError

BACKENDS = ("local", "ray")
WINDOW_PER_WORKER = 4  # tasks in flight per worker: enough to keep each busy, bounded
# A local worker process is replaced after this many tasks: PyBullet never frees the point
# lists of collision hulls (about 1.7 MB a tote), so a worker's memory stays bounded.
TASKS_PER_WORKER = 500


@dataclass(frozen=True)
class Backend:
    """Where the workers run: local processes, or a Ray cluster (`address` None starts a
    Ray instance on this machine with one CPU per worker)."""

    name: str = "local"
    address: str | None = None

    def validate(self) -> None:
        """Bad flags, Ray missing, or nothing at the address: a usage error before a run
        claims its folder."""
        if self.name not in BACKENDS:
            raise UsageError(f"unknown backend {self.name!r}; choose from {', '.join(BACKENDS)}")
        if self.address is not None and self.name != "ray":
            raise UsageError("--ray-address needs --backend ray")
        if self.name == "ray":
            if importlib.util.find_spec("ray") is None:
                raise UsageError("--backend ray needs Ray: pip install 'picksim[ray]'")
            if self.address is not None:
                _check_reachable(self.address)


LOCAL = Backend()


def ordered_map(work: Callable[[Any], Any], tasks: Iterable[Any],
                initializer: Callable[..., None], initargs: tuple, workers: int,
                backend: Backend = LOCAL,
                cleanup: Callable[[], None] | None = None) -> Iterator[Any]:
    """work(task) for every task, in order, on `workers` initialised workers. One local
    worker runs in this process (then `cleanup` releases what the initializer made). The
    tasks may be endless: the caller stops when it has enough."""
    backend.validate()
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    if backend.name == "ray":
        yield from _ray_map(work, tasks, initializer, initargs, workers, backend.address)
        return
    if workers == 1:
        initializer(*initargs)
        try:
            yield from map(work, tasks)
        finally:
            if cleanup is not None:
                cleanup()
        return
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_start_worker,
                               initargs=(os.getpid(), initializer, *initargs),
                               max_tasks_per_child=TASKS_PER_WORKER)
    try:
        # A sliding window, not pool.map over chunks: a chunk waits for its slowest task
        # while the other workers idle (episodes differ up to fivefold in length). The next
        # task is submitted before a result is handed on, so the workers never wait on the
        # caller.
        pending = iter(tasks)
        window = deque(pool.submit(work, task)
                       for task in itertools.islice(pending, WINDOW_PER_WORKER * workers))
        while window:
            done = window.popleft()
            for task in itertools.islice(pending, 1):
                window.append(pool.submit(work, task))
            yield done.result()
    except BrokenProcessPool:
        raise UsageError("a worker process died (killed, or out of memory); what was done "
                         "is kept: run the same command again to resume") from None
    finally:
        _stop(pool)


PR_SET_PDEATHSIG = 1  # prctl(2): the signal this process gets when its parent ends


def _start_worker(parent: int, initializer: Callable[..., None], *initargs: Any) -> None:
    """End with the run: a parent killed outright (SIGKILL, or SIGTERM, which skips the
    pool's shutdown) left its workers computing episodes nobody would read. Linux only;
    elsewhere the workers outlive such a parent as before."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent ended before the call took effect
            os._exit(1)
    initializer(*initargs)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Drop the tasks not started and end the workers now: a caller that stopped early
    (it had enough) must not wait for episodes it will never read."""
    processes = list((pool._processes or {}).values())  # the executor cannot kill its own
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join()


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast on an address nothing listens at (Ray itself retries for minutes)."""
    if address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except (OSError, ValueError):
        raise UsageError(f"cannot reach Ray at {address}: nothing answers there "
                         "(give host:port of a running cluster's head)") from None


class _RayWorker:
    """One Ray actor: the driver's import path and folder, then the initializer."""

    def __init__(self, initializer: Callable[..., None], initargs: tuple, path: list[str],
                 folder: str) -> None:
        sys.path[:0] = [p for p in path if p not in sys.path]
        if os.path.isdir(folder):  # on a cluster: the same path on a shared file system
            os.chdir(folder)
        initializer(*initargs)

    def run(self, work: Callable[[Any], Any], task: Any) -> Any:
        return work(task)


# Ray's own switch for single-machine use: with it off, Ray takes the loopback address as
# this node's, and the GCS, the raylet and every worker listen on 127.0.0.1 only. Ray has
# no authentication by default and its docs warn against exposing it to any network, so a
# head started here for one machine's run must not listen on the host's interfaces.
RAY_LOOPBACK_SWITCH = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def start_local_ray(cpus: int) -> None:
    """Start a Ray instance for this machine alone, listening on loopback only."""
    os.environ[RAY_LOOPBACK_SWITCH] = "0"  # inherited by the raylet and its workers
    import ray
    from ray._private import ray_constants

    ray_constants.ENABLE_RAY_CLUSTER = False  # read when ray was imported: set it too
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False,
             logging_level="ERROR")


def _ray_map(work: Callable[[Any], Any], tasks: Iterable[Any],
             initializer: Callable[..., None], initargs: tuple, workers: int,
             address: str | None) -> Iterator[Any]:
    import ray
    from ray.exceptions import RayActorError, RayTaskError

    started_here = not ray.is_initialized()
    if started_here:
        try:
            if address is None:
                start_local_ray(workers)
            else:
                ray.init(address=address, include_dashboard=False, log_to_driver=False,
                         logging_level="ERROR")
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UsageError(f"cannot reach Ray at {address}: "
                             f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                             ) from None
    actor = ray.remote(num_cpus=1)(_RayWorker)
    pool = [actor.remote(initializer, initargs, list(sys.path), os.getcwd())
            for _ in range(workers)]
    in_flight: deque = deque()
    try:
        for index, task in enumerate(tasks):
            in_flight.append(pool[index % workers].run.remote(work, task))
            if len(in_flight) >= WINDOW_PER_WORKER * workers:
                yield ray.get(in_flight.popleft())
        while in_flight:
            yield ray.get(in_flight.popleft())
    except RayActorError as exc:
        raise UsageError(f"a Ray worker died ({type(exc).__name__}); what was finished is "
                         "kept: rerun the same command to resume") from None
    except RayTaskError as exc:
        cause = exc.cause if exc.cause is not None else exc
        if isinstance(cause, UsageError):
            raise cause from None
        raise UsageError(f"a Ray task failed: {type(cause).__name__}: {cause}") from None
    finally:
        for handle in pool:
            ray.kill(handle)
        if started_here:
            ray.shutdown()
