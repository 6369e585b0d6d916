"""Worker pools for scenes and episodes: one ordered map, by local processes or on Ray.

A worker keeps its state (a PyBullet client, a loaded model) in a module-level dict that
an initializer fills once; results come back in task order, so what a run writes does
not depend on how many workers made it, nor on the backend. Ray is imported only when
`--backend ray` asks for it (the optional extra `picksim[ray]`).
"""

from __future__ import annotations

import contextlib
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
_END = object()  # the end of a task iterator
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
    """work(task) for every task, in order, on `workers` initialised workers
    (`WorkerPool`). The tasks may be endless: the caller stops when it has enough."""
    with WorkerPool(initializer, initargs, workers, backend, cleanup) as pool:
        yield from pool.map(work, tasks)


def check_workers(workers: int, backend: Backend = LOCAL) -> None:
    """A worker count and backend a pool can start, or a usage error."""
    backend.validate()
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")


class WorkerPool:
    """Workers started, and their initializer running, from the moment the pool is
    entered, so that a caller can do its own setup meanwhile; `check` then waits for them
    and raises what an initializer raised (a bad checkpoint: the caller's usage error,
    before it touches its output). One local worker runs in this process (and `cleanup`
    releases what the initializer made there); more are processes, or Ray actors."""

    def __init__(self, initializer: Callable[..., None], initargs: tuple, workers: int,
                 backend: Backend = LOCAL, cleanup: Callable[[], None] | None = None) -> None:
        check_workers(workers, backend)
        self.initializer, self.initargs, self.workers = initializer, initargs, workers
        self.backend, self.cleanup = backend, cleanup
        self._pool: ProcessPoolExecutor | None = None
        self._ray: _RayActors | None = None
        self._probes: list = []

    def __enter__(self) -> WorkerPool:
        if self.backend.name == "ray":
            self._ray = _RayActors(self.initializer, self.initargs, self.workers,
                                   self.backend.address)
        elif self.workers == 1:
            self.initializer(*self.initargs)
        else:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_worker,
                initargs=(os.getpid(), self.initializer, *self.initargs),
                max_tasks_per_child=TASKS_PER_WORKER)
            # A process starts at each submit: one probe per worker starts them all now.
            self._probes = [self._pool.submit(_initialised) for _ in range(self.workers)]
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            _stop(self._pool)
        elif self._ray is not None:
            self._ray.stop()
        elif self.cleanup is not None:
            self.cleanup()

    def check(self) -> None:
        """Wait until the workers are initialised; raise what an initializer raised."""
        try:
            for probe in self._probes:
                probe.result()
        except BrokenProcessPool:
            raise _died() from None
        if self._ray is not None:
            self._ray.check()

    def map(self, work: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        """work(task) for every task, in order."""
        if self._ray is not None:
            yield from self._ray.map(work, tasks)
            return
        if self._pool is None:
            yield from map(work, tasks)
            return
        try:
            # A sliding window, not pool.map over chunks: a chunk waits for its slowest
            # task while the other workers idle (episodes differ up to fivefold in
            # length). The next task is submitted before a result is handed on, so the
            # workers never wait on the caller.
            pending = iter(tasks)
            window = deque(self._pool.submit(_call, work, task) for task in
                           itertools.islice(pending, WINDOW_PER_WORKER * self.workers))
            while window:
                done = window.popleft()
                for task in itertools.islice(pending, 1):
                    window.append(self._pool.submit(_call, work, task))
                yield done.result()
        except BrokenProcessPool:
            raise _died() from None


def _died() -> UsageError:
    return UsageError("a worker process died (killed, or out of memory); what was done "
                      "is kept: run the same command again to resume")


# What this worker process's initializer raised: its probe and every task raise it again,
# so that the caller sees the reason (a pool whose initializer raises is only "broken").
_init_error: list[BaseException] = []


def _initialised() -> None:
    if _init_error:
        raise _init_error[0]


def _call(work: Callable[[Any], Any], task: Any) -> Any:
    _initialised()
    return work(task)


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
    try:
        initializer(*initargs)
    except Exception as exc:  # handed to the caller by the probe, not lost in a broken pool
        _init_error.append(exc)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Drop the tasks not started and end the workers now: a caller that stopped early
    (it had enough) must not wait for episodes it will never read. Then wait for the
    executor's manager thread to finish its teardown: left running, it closes its wake-up
    pipe while the interpreter's exit hook writes to that pipe without the executor's lock
    (CPython's concurrent.futures.process._python_exit), an "OSError: Bad file descriptor"
    traceback printed after a run that had finished."""
    processes = list((pool._processes or {}).values())  # the executor cannot kill its own
    manager = pool._executor_manager_thread  # shutdown(wait=False) forgets it
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join()
    if manager is not None:
        manager.join()  # the workers are gone, so it finds them dead and ends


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
    """One Ray actor: the driver's import path and folder, then the initializer (what it
    raises is raised again by `ready` and every `run`, as a local worker's)."""

    def __init__(self, initializer: Callable[..., None], initargs: tuple, path: list[str],
                 folder: str) -> None:
        sys.path[:0] = [p for p in path if p not in sys.path]
        if os.path.isdir(folder):  # on a cluster: the same path on a shared file system
            os.chdir(folder)
        self.error: Exception | None = None
        try:
            initializer(*initargs)
        except Exception as exc:
            self.error = exc

    def ready(self) -> None:
        if self.error is not None:
            raise self.error

    def run(self, work: Callable[[Any], Any], task: Any) -> Any:
        self.ready()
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


class _RayActors:
    """`WorkerPool`'s workers on Ray: one actor per worker, each task to the next free one."""

    def __init__(self, initializer: Callable[..., None], initargs: tuple, workers: int,
                 address: str | None) -> None:
        import ray

        self.started_here = not ray.is_initialized()
        if self.started_here:
            try:
                if address is None:
                    start_local_ray(workers)
                else:
                    ray.init(address=address, include_dashboard=False, log_to_driver=False,
                             logging_level="ERROR")
            except (ConnectionError, RuntimeError, ValueError) as exc:
                first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise UsageError(f"cannot reach Ray at {address}: {first}") from None
        actor = ray.remote(num_cpus=1)(_RayWorker)
        self.actors = [actor.remote(initializer, initargs, list(sys.path), os.getcwd())
                       for _ in range(workers)]

    def check(self) -> None:
        import ray

        with self._errors():
            ray.get([a.ready.remote() for a in self.actors])

    def map(self, work: Callable[[Any], Any], tasks: Iterable[Any]) -> Iterator[Any]:
        """work(task) in task order, each task to the next actor that is free (dealt in turn,
        a slow episode held back every task queued behind it on its actor), at most
        WINDOW_PER_WORKER per actor run ahead of the first result not yet handed on."""
        import ray

        pending = iter(tasks)
        idle = list(self.actors)
        running: dict[Any, tuple[int, Any]] = {}  # result ref -> (task index, its actor)
        finished: dict[int, Any] = {}
        submitted = handed = 0
        exhausted = False
        with self._errors():
            while True:
                while (idle and not exhausted
                       and submitted - handed < WINDOW_PER_WORKER * len(self.actors)):
                    task = next(pending, _END)
                    if task is _END:
                        exhausted = True
                        break
                    actor = idle.pop()
                    running[actor.run.remote(work, task)] = (submitted, actor)
                    submitted += 1
                if not running:
                    return
                (ready,), _ = ray.wait(list(running), num_returns=1)
                index, actor = running.pop(ready)
                idle.append(actor)
                finished[index] = ray.get(ready)
                while handed in finished:
                    yield finished.pop(handed)
                    handed += 1

    @contextlib.contextmanager
    def _errors(self) -> Iterator[None]:
        """Ray's wrapped failures as one line each; a task's usage error as itself."""
        from ray.exceptions import RayActorError, RayTaskError

        try:
            yield
        except RayActorError as exc:
            raise UsageError(f"a Ray worker died ({type(exc).__name__}); what was finished "
                             "is kept: rerun the same command to resume") from None
        except RayTaskError as exc:
            cause = exc.cause if exc.cause is not None else exc
            if isinstance(cause, UsageError):
                raise cause from None
            raise UsageError(f"a Ray task failed: {type(cause).__name__}: {cause}") from None

    def stop(self) -> None:
        import ray

        for handle in self.actors:
            ray.kill(handle)
        if self.started_here:
            ray.shutdown()
