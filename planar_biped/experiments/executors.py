"""Where trials run: this process, local worker processes or a Dask cluster, and what survives a failure.

Every many-trial experiment (the robustness map, random pushes) hands picklable
``TrialSpec`` objects to a ``TrialRunner``, which submits them to a
``concurrent.futures.Executor``: ``SerialExecutor`` (one worker), a local process pool
(``local_pool``) or a Dask client's executor (``cluster_executor``). The runner rebuilds a
local pool whose worker died and re-runs the trials it lost; a trial that raises comes back
as its exception, which the experiment records as a ``TrialError`` and goes on. Result files
are written with ``write_atomic``, so an interrupted run leaves the old file or the new one.
"""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import signal
import threading
import time
import traceback
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, NamedTuple
from urllib.parse import urlsplit

from ..errors import ParameterError
from ..model.spec import load_spec
from .push import normalise_angle
from .sweep import TrialSpec

#: A trial whose worker process died this many times is reported as an error instead of being
#: run again (Dask's default ``distributed.scheduler.allowed-failures`` is the same).
MAX_WORKER_DEATHS = 3


#: How often a local worker checks that the map's process is still there [s].
WATCH_PERIOD = 1.0


#: How long to wait for a Dask scheduler to answer [s].
CONNECT_TIMEOUT = 30.0


def family_file(robot: str, family_path: str | Path | None) -> str:
    """The family file of a map's trials: ``family_path``, or the robot's own (``RobotSpec.family_path``)."""
    return str(family_path) if family_path else str(load_spec(robot).family_path)


def file_sha256(path: str | Path) -> str | None:
    """SHA-256 of a file's bytes, or None if it cannot be read."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


@dataclass
class TrialError:
    """A trial (or a cell's search) that raised instead of giving a verdict.

    Attributes:
        phase: push start, as a fraction of T* into the step [-].
        direction_deg: push direction from forward [deg].
        strategy: the strategy.
        force_N: the push force [N] (None: the search itself raised).
        duration_s: push duration [s].
        error: the exception's type and message.
        traceback: where it was raised (the worker's traceback when it has one).
    """

    phase: float
    direction_deg: float
    strategy: str
    force_N: float | None
    duration_s: float
    error: str
    traceback: str = field(repr=False)

    @classmethod
    def of(cls, spec: TrialSpec, exc: BaseException, force: float | None = None) -> TrialError:
        """The error ``exc`` of the trial ``spec`` (``force`` None: of its search)."""
        return cls(spec.phase, normalise_angle(spec.direction), spec.strategy, force, spec.duration,
                   f"{type(exc).__name__}: {exc}", "".join(traceback.format_exception(exc)))

    def to_json(self) -> dict[str, Any]:
        """The error as JSON values."""
        return asdict(self)


class WorkerDied(RuntimeError):
    """A trial's worker process died ``MAX_WORKER_DEATHS`` times while it ran."""


class SerialExecutor(Executor):
    """Runs each call at once, in this process: the executor of a one-worker map."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future:
        """Call ``fn(*args, **kwargs)`` now; the returned future holds its result or its exception."""
        future: Future = Future()
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:  # reported through the future, as any executor does
            future.set_exception(exc)
        else:
            future.set_result(result)
        return future


def local_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` fresh local worker processes, which end when this process does, however it ends.

    They are started by a fork server, not forked from this process, which may run threads
    (a progress bar, a broken pool's manager) when a pool is rebuilt. Each watches this
    process (``exit_with``), so that a ``kill -9`` of the map leaves no worker behind.
    """
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("forkserver"),
                               initializer=exit_with, initargs=(os.getpid(),))


def exit_with(pid: int) -> None:
    """In a worker process: exit as soon as process ``pid`` (the map's) is gone, checked every ``WATCH_PERIOD``."""
    def watch() -> None:
        while True:
            time.sleep(WATCH_PERIOD)
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                break
            except PermissionError:  # the pid now belongs to another user's process: ours is gone
                break
        os.kill(os.getpid(), signal.SIGKILL)  # nobody is left to receive this worker's trials

    threading.Thread(target=watch, name="exit-with-the-map", daemon=True).start()


class _Pending(NamedTuple):
    tag: Any
    spec: TrialSpec
    deaths: int


class TrialRunner:
    """Submits trials to an executor and hands back their outcomes, re-running those a dead worker lost.

    With ``executor`` None it owns its executor: this process for one worker, else a local
    pool (``local_pool``) that it rebuilds when a worker process dies, running the trials
    that were in flight again (each at most ``MAX_WORKER_DEATHS`` times). A given executor
    (a Dask client's, say) is used as it is.

    Args:
        trial: the function that runs one ``TrialSpec`` (picklable by reference).
        workers: local worker processes when ``executor`` is None.
        executor: any ``concurrent.futures.Executor``.
    """

    def __init__(self, trial: Callable[[TrialSpec], Any], workers: int = 1, executor: Executor | None = None):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ParameterError(f"workers must be a positive integer, got {workers!r}")
        self.trial, self.workers, self.owned = trial, workers, executor is None
        self.executor: Executor = executor if executor is not None else self._new()
        self.pending: dict[Future, _Pending] = {}
        self.restarts = 0

    def _new(self) -> Executor:
        return SerialExecutor() if self.workers == 1 else local_pool(self.workers)

    def submit(self, tag: Any, spec: TrialSpec, deaths: int = 0) -> None:
        """Run ``spec``; its outcome comes back from ``collect`` with ``tag``."""
        try:
            future = self.executor.submit(self.trial, spec)
        except BrokenExecutor:
            if not self.owned:
                raise
            self._rebuild()
            future = self.executor.submit(self.trial, spec)
        self.pending[future] = _Pending(tag, spec, deaths)

    def collect(self) -> list[tuple[Any, TrialSpec, Any]]:
        """Wait for at least one trial; (tag, spec, its result or the exception it raised) of each finished."""
        if not self.pending:
            return []
        done, _ = wait(list(self.pending), return_when=FIRST_COMPLETED)
        out, lost = [], []
        for future in done:
            job = self.pending.pop(future)
            exc = future.exception()
            if isinstance(exc, KeyboardInterrupt):  # a worker was interrupted with us: stop
                raise exc
            if isinstance(exc, BrokenExecutor) and self.owned:
                lost.append(job)
            else:
                out.append((job.tag, job.spec, future.result() if exc is None else exc))
        if lost:
            # The whole pool is gone: whatever it had not finished is lost with it.
            for future, job in list(self.pending.items()):
                if future.done() and future.exception() is None:
                    out.append((job.tag, job.spec, future.result()))
                else:
                    lost.append(job)
            self.pending.clear()
            self._rebuild()
            for job in lost:
                if job.deaths + 1 >= MAX_WORKER_DEATHS:
                    out.append((job.tag, job.spec, WorkerDied(
                        f"a worker process died {job.deaths + 1} times while running this trial")))
                else:
                    self.submit(job.tag, job.spec, job.deaths + 1)
        return out

    def _rebuild(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._new()
        self.restarts += 1

    def cancel(self) -> None:
        """Cancel every trial not started yet (those running finish, their outcomes dropped)."""
        for future in self.pending:
            future.cancel()
        self.pending.clear()

    def close(self) -> None:
        """Cancel what is queued and, if the executor is ours, shut it down."""
        self.cancel()
        if self.owned:
            self.executor.shutdown(wait=True, cancel_futures=True)


def write_atomic(path: str | Path, text: str) -> None:
    """Replace ``path``'s content by ``text`` in one step: a reader (or a crash) sees the old file or the new one.

    The text goes to a temporary file in the same directory, is flushed to disk, then
    renamed over ``path`` (``os.replace``, atomic on POSIX and Windows).
    """
    path = Path(path)
    # An ordinary exclusive create (not mkstemp's 0600), so the file gets the umask's permissions.
    tmp = path.resolve().parent / f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.tmp"
    try:
        with open(tmp, "x", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        with suppress(OSError):
            os.unlink(tmp)
        raise


def check_scheduler_address(address: str) -> str:
    """``address`` if it reads tcp://HOST:PORT.

    Raises:
        ParameterError: another form.
    """
    parts = urlsplit(address)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme != "tcp" or not parts.hostname or port is None or parts.path not in ("", "/"):
        raise ParameterError(f"a scheduler address reads tcp://HOST:PORT, got {address!r}")
    return address


def worker_identity(robot: str, family_path: str) -> dict[str, Any]:
    """What a worker would run the trials with: the package's version and the robot files' SHA-256."""
    import planar_biped

    spec = load_spec(robot)
    return {"version": planar_biped.__version__, "urdf_sha256": file_sha256(spec.urdf),
            "description_sha256": None if spec.source is None else file_sha256(spec.source),
            "family_sha256": file_sha256(family_file(robot, family_path))}


@contextmanager
def cluster_executor(address: str, robot: str = "biped7",
                     family_path: str | Path | None = None) -> Iterator[Executor]:
    """An executor that runs trials on the Dask cluster whose scheduler is at ``address`` (tcp://HOST:PORT).

    Before any trial, every connected worker is checked: one thread per worker process (the
    robot's models are per process, not per thread), and the same package version and
    robot files as here, at the same paths (the trials name them by path).

    Raises:
        ParameterError: a bad address, no worker, or a worker that cannot run the trials.
        OSError: the scheduler does not answer within ``CONNECT_TIMEOUT``.
    """
    from distributed import Client

    check_scheduler_address(address)
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except OSError as exc:
        raise OSError(f"no Dask scheduler answers at {address} ({exc}): start one (dask scheduler), "
                      "or check the address") from None
    try:
        threads = client.nthreads()
        if not threads:
            raise ParameterError(f"no worker is connected to the scheduler at {address}: start some "
                                 f"(dask worker {address} --nthreads 1)")
        many = sorted(w for w, n in threads.items() if n != 1)
        if many:
            raise ParameterError(f"worker {many[0]} runs {threads[many[0]]} threads: trials share the robot's "
                                 "models within a process, so start workers with --nthreads 1")
        family = family_file(robot, family_path)
        here = worker_identity(robot, family)
        for worker, identity in sorted(client.run(worker_identity, robot, family).items()):
            differ = [k for k in here if identity.get(k) != here[k]]
            if differ:
                raise ParameterError(f"worker {worker} cannot run these trials: its {', '.join(differ)} differ "
                                     f"({identity}); install the same planar_biped, with the robot "
                                     f"{robot} and its family {family} at the same paths, on every worker")
        executor = client.get_executor()
        try:
            yield executor
        finally:
            executor.shutdown(wait=False)
    finally:
        client.close()
