"""The one worker pool: run a function over many inputs (files) in parallel processes.

Every stage that works file by file (dataset generation, preprocessing, synthesis, the
benchmark, scoring) goes through :func:`run_jobs`, so they all behave the same way:

- **Processes, started by "spawn".** The engine's and torch's thread pools do not survive a
  ``fork``, and a spawned child starts clean whatever its parent did.
- **One thread per worker.** Each worker sets the engine to one thread and limits torch (and
  the BLAS libraries under numpy) to one thread: the processes fill the cores, the threads
  inside them would only fight over them. Inline (one worker) the engine keeps its threads.
- **At most one worker per core and per input**, whatever was asked: more only costs start-up
  time and memory. :attr:`JobResults.capped` tells the caller when the request was cut.
- **Every input gets an outcome, in input order.** A job that raises -- any exception, a
  :class:`MemoryError` or a torch error as much as a :class:`~cams.errors.CamsError` -- gives a
  :class:`JobError` that names its input; the other inputs still run. A worker process that
  dies (killed for memory, a crash) fails the inputs it left unfinished, each with a sentence.
  Only ``KeyboardInterrupt`` and ``SystemExit`` stop the batch.
- **Ctrl-C is the parent's business.** Workers ignore SIGINT (a terminal sends it to the
  whole process group) and are started with it blocked, so a Ctrl-C while they are still
  importing prints nothing from them; the parent cancels what has not started, stops the
  workers and raises ``KeyboardInterrupt`` once.

Jobs must be picklable: a module-level function (or a :func:`functools.partial` of one) and
plain inputs. The same inputs give the same outcomes, whatever the number of workers.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, Generic, TypeVar

from cams.errors import CamsError, InvalidInputError

__all__ = [
    "JobError",
    "JobResults",
    "available_cores",
    "job_error",
    "plan_workers",
    "run_jobs",
    "run_on_ray",
]

In = TypeVar("In")
Out = TypeVar("Out")

#: Environment variables that cap the thread pools of the libraries a job may import.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@dataclass(frozen=True)
class JobError:
    """Why one input failed.

    Attributes:
        item: the input, as the caller's ``label`` names it (a file name).
        kind: the exception's class name (``"MotionFileError"``, ``"MemoryError"``...).
        message: one sentence that names the input.
    """

    item: str
    kind: str
    message: str


@dataclass(frozen=True)
class JobResults(Generic[Out]):
    """What :func:`run_jobs` returns.

    Attributes:
        outcomes: one per input, in input order: the job's return value or a :class:`JobError`.
        workers: the worker processes used (1: the jobs ran in the calling process).
        requested: the workers asked for (the cores when none were named).
    """

    outcomes: tuple[Out | JobError, ...]
    workers: int
    requested: int

    @property
    def capped(self) -> bool:
        """Whether fewer workers ran than were asked for (more than the cores or inputs)."""
        return self.workers < self.requested

    @property
    def values(self) -> list[Out]:
        """The return values of the jobs that succeeded, in input order."""
        return [o for o in self.outcomes if not isinstance(o, JobError)]

    @property
    def errors(self) -> list[JobError]:
        """The failures, in input order."""
        return [o for o in self.outcomes if isinstance(o, JobError)]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, where the system has one)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def plan_workers(requested: int | None, items: int) -> int:
    """The worker processes :func:`run_jobs` starts: ``min(requested, cores, items)``, >= 1.

    Args:
        requested: workers asked for; ``None`` or 0 for one per core.
        items: the number of inputs.

    Raises:
        InvalidInputError: ``requested`` is negative or not a whole number.
    """
    if isinstance(requested, bool) or not isinstance(requested, int | None):
        raise InvalidInputError(f"workers must be a whole number, got {requested!r}")
    if requested is not None and requested < 0:
        raise InvalidInputError(f"workers must be 0 (one per core) or more, got {requested}")
    cores = available_cores()
    return max(1, min(requested or cores, cores, items))


def run_jobs(
    fn: Callable[[In], Out],
    items: Sequence[In],
    workers: int | None = None,
    progress: Callable[[str], None] | None = None,
    label: Callable[[In], str] = str,
) -> JobResults[Out]:
    """Run ``fn`` on every input, in worker processes, and collect every outcome.

    Args:
        fn: the job; picklable (a module-level function or a ``functools.partial`` of one).
        items: the inputs; picklable.
        workers: worker processes wanted; ``None`` or 0: one per core. Capped at the cores and
            at ``len(items)``; with one, the jobs run in this process.
        progress: called with an input's label each time one finishes (in finishing order).
        label: names an input in errors and progress (``str`` by default: a path's text).

    Returns:
        the outcomes in input order, and the workers used.

    Raises:
        InvalidInputError: ``workers`` is negative.
        KeyboardInterrupt: Ctrl-C; the workers are stopped first, unfinished jobs dropped.
    """
    used = plan_workers(workers, len(items))
    requested = workers or available_cores()
    names = [label(item) for item in items]
    outcomes: list[Any] = [None] * len(items)
    if used == 1:
        for index, item in enumerate(items):
            outcomes[index] = _call(fn, item, names[index])
            if progress is not None:
                progress(names[index])
    else:
        _run_in_pool(fn, items, names, used, outcomes, progress)
    return JobResults(outcomes=tuple(outcomes), workers=used, requested=requested)


def _run_in_pool(
    fn: Callable[[In], Any],
    items: Sequence[In],
    names: list[str],
    workers: int,
    outcomes: list[Any],
    progress: Callable[[str], None] | None,
) -> None:
    pool = ProcessPoolExecutor(
        max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker
    )
    try:
        # The workers are spawned during these submits: they inherit the blocked SIGINT.
        with _sigint_blocked():
            futures: dict[Future[Any], int] = {
                pool.submit(_call, fn, item, name): index
                for index, (item, name) in enumerate(zip(items, names, strict=True))
            }
        for future in as_completed(futures):
            index = futures[future]
            outcomes[index] = _collect(future, names[index])
            if progress is not None:
                progress(names[index])
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)


@contextlib.contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread while workers are spawned (they inherit the mask).

    A worker that receives SIGINT while it is still importing, before its initializer could
    ignore the signal, would print a KeyboardInterrupt traceback; blocked, the signal waits and
    is discarded when the initializer ignores it. CPython's resource tracker is started the same
    way. A Ctrl-C meant for this process is delivered when the block ends.
    """
    if not hasattr(signal, "pthread_sigmask"):  # Windows: no process groups to worry about
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (they ignore SIGINT)."""
    # ProcessPoolExecutor has no public way to end running jobs before Python 3.14
    # (terminate_workers); without this, Ctrl-C would wait for every running job to finish.
    # Read before shutdown(), which forgets the processes.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError, ValueError):  # already gone
            process.terminate()
    for process in processes:
        with contextlib.suppress(OSError, ValueError):
            process.join(timeout=5)


def _init_worker() -> None:
    """Each worker: ignore Ctrl-C (the parent handles it), one engine and one torch thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # also discards a SIGINT pending since spawn
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    for variable in _THREAD_VARIABLES:  # read by torch and BLAS when they are first imported
        os.environ[variable] = "1"
    from cams.geometry import set_num_threads

    set_num_threads(1)
    torch = sys.modules.get("torch")  # only if something imported it: importing costs seconds
    if torch is not None:
        torch.set_num_threads(1)


def _call(fn: Callable[[In], Out], item: In, name: str) -> Out | JobError:
    """Run one job; every exception but Ctrl-C and exit becomes the input's :class:`JobError`."""
    try:
        return fn(item)
    except Exception as err:  # one bad input must not end the batch
        return job_error(name, err)


def _collect(future: Future[Any], name: str) -> Any:
    """A finished future's outcome; a worker that died fails the input it was running."""
    try:
        return future.result()
    except BrokenProcessPool:
        return JobError(
            name,
            "BrokenProcessPool",
            f"{name}: the worker process running it died (killed for memory, or a crash); "
            "the inputs it had not finished were not run",
        )
    except Exception as err:  # e.g. a result that cannot be pickled
        return job_error(name, err)


def job_error(name: str, err: Exception) -> JobError:
    """The :class:`JobError` of input ``name`` failing with ``err``: one sentence that names
    the input (a job runner's own failures, Ray's included, are reported the same way)."""
    if isinstance(err, MemoryError):
        detail = f" ({err})" if str(err) else ""
        message = f"not enough memory{detail}"
    elif type(err).__name__ == "OutOfMemoryError" or _is_torch_allocation_failure(err):
        # torch's CPU allocator raises a RuntimeError, CUDA an OutOfMemoryError: both are a
        # machine too small for this input, not a bug.
        message = "not enough memory (torch could not allocate a tensor)"
    elif isinstance(err, OSError) and err.strerror and err.filename is not None:
        message = f"{err.strerror}: {os.fsdecode(err.filename)}"
    elif isinstance(err, CamsError | OSError):
        message = str(err)
    else:
        # Not one of ours: a bug or a library's failure; say what it was and go on.
        message = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
    if name not in message:
        message = f"{name}: {message}"
    return JobError(name, type(err).__name__, message)


def _is_torch_allocation_failure(err: Exception) -> bool:
    text = str(err)
    return isinstance(err, RuntimeError) and (
        "DefaultCPUAllocator" in text or "can't allocate memory" in text
    )


def run_on_ray(
    address: str,
    fn: Callable[[In], Out],
    items: Sequence[In],
    label: Callable[[In], str] = str,
    received: Callable[[int, Out], None] | None = None,
) -> list[Out | JobError]:
    """Run ``fn`` on every input as a Ray task on the cluster at ``address`` (or the Ray this
    process has started already), one CPU each: the outcomes in input order, as
    :func:`run_jobs` gives them.

    ``received(index, value)`` is called here, in the driver, as each success comes back (in
    finishing order): where its files are written, since a cluster's nodes need not share a
    disk. A task's exception becomes a :class:`JobError` naming its input.

    Raises:
        InvalidInputError: Ray is not installed, or no cluster answers at ``address``.
        KeyboardInterrupt: Ctrl-C; the tasks not yet finished are cancelled.
    """
    try:
        import ray
    except ImportError:
        raise InvalidInputError(
            "--ray needs Ray, which is not installed: pip install 'cams[ray]'"
        ) from None
    if not ray.is_initialized():
        try:
            ray.init(address=address, log_to_driver=False)
        except Exception as err:  # Ray raises ConnectionError, RuntimeError, ValueError...
            raise InvalidInputError(f"cannot reach a Ray cluster at {address!r}: {err}") from None
    # Ray takes a plain function, not a partial: the job travels as an argument.
    task: Any = ray.remote(num_cpus=1, max_retries=0)(_apply)
    pending = {task.remote(fn, item): i for i, item in enumerate(items)}
    outcomes: list[Any] = [None] * len(items)
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(ready[0])
            try:
                value = ray.get(ready[0])
            except Exception as err:  # a task's exception arrives wrapped (RayTaskError.cause)
                cause = getattr(err, "cause", None)
                outcomes[index] = job_error(
                    label(items[index]), cause if isinstance(cause, Exception) else err
                )
                continue
            outcomes[index] = value
            if received is not None:
                received(index, value)
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    return outcomes


def _apply(fn: Callable[[In], Out], item: In) -> Out:
    """``fn(item)``: the one function Ray tasks run."""
    return fn(item)
