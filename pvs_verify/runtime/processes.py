"""Local worker processes: the one pool of long work (:class:`WorkerPool`, used by the sweep
and the repair's search), and work run under a time budget (:func:`within`).

Each worker leaves Ctrl-C to its parent, ends quietly on SIGTERM, and never outlives its
parent: on Linux the kernel kills a worker when its parent dies, however it dies
(``prctl(PR_SET_PDEATHSIG, SIGKILL)``); elsewhere a thread in each worker ends it within a
second of its parent's death. What the workers are set up with (signals, the collector, the
allocator) is theirs: nothing here changes the process that makes the pool.
"""

import ctypes
import gc
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from types import TracebackType
from typing import Any

__all__ = ["worker_setup", "keep_freed_memory", "KEPT_BLOCK", "KEPT_TOP", "pool_options", "within",
           "WorkerPool", "WorkerDied"]

#: prctl's option that names the signal a process gets when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1
#: mallopt's parameters (glibc's malloc.h): the size from which a block is mapped on its own,
#: and the free memory at the heap's top beyond which it is given back.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: What :func:`keep_freed_memory` sets them to [bytes].
KEPT_BLOCK, KEPT_TOP = 64 << 20, 128 << 20


def keep_freed_memory() -> bool:
    """Ask glibc's allocator to keep freed memory for this process's next allocations: blocks
    up to :data:`KEPT_BLOCK` from the heap (not mapped on their own and unmapped when freed),
    and up to :data:`KEPT_TOP` of free memory at the heap's top kept. A sweep's worker
    allocates and frees the same few megabytes of run arrays in every batch; given back each
    time, every page is faulted in and zeroed by the kernel again on its first touch (measured:
    some 90 page faults and 0.3 ms of system time per scenario, against none). For pool
    workers (:func:`worker_setup`) and processes that are the caller's own (a benchmark's).
    Returns whether the allocator took both (False off glibc: nothing is changed)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, KEPT_BLOCK)) & bool(mallopt(_M_TRIM_THRESHOLD,
                                                                        KEPT_TOP))


def _end_when_orphaned(parent):
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


def worker_setup(parent: int) -> None:
    """A pool worker's initializer: ``parent`` is the pid of the process that made the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    else:
        threading.Thread(target=_end_when_orphaned, args=(parent,), daemon=True).start()
    if os.getppid() != parent:          # the parent died before the kernel was told
        os._exit(1)
    # What the worker inherited (some 180,000 objects once a sweep's closed loops and the sympy
    # derivations are built) lives as long as it does: frozen, the collector does not scan it
    # again in every full collection (measured: 0.66 -> 0.05 ms of collection per scenario).
    gc.freeze()
    keep_freed_memory()


def pool_options() -> dict[str, Any]:
    """Keyword arguments of ``ProcessPoolExecutor`` for workers set up by
    :func:`worker_setup`."""
    return {"initializer": worker_setup, "initargs": (os.getpid(),)}


def _deliver(pipe, fn, args, parent):
    worker_setup(parent)
    try:
        outcome = (True, fn(*args))
    except BaseException as exc:            # noqa: BLE001 - handed to the parent as it is
        outcome = (False, exc)
    try:
        pipe.send(outcome)
    except Exception as exc:                # noqa: BLE001 - an outcome that does not pickle
        pipe.send((False, RuntimeError(f"{type(exc).__name__}: {exc}")))
    pipe.close()


def within(seconds: float, fn: Callable[..., Any], *args: Any) -> tuple[bool, Any]:
    """``fn(*args)`` computed in a forked child process that is killed after ``seconds``
    (work such as big-integer arithmetic cannot be stopped by a signal in this process).

    Returns
    -------
    (bool, value)
        (True, the value) when it finished in time, (False, None) when it did not. An
        exception raised by ``fn`` is raised here; a child that dies is a ``RuntimeError``.
    """
    import multiprocessing

    context = multiprocessing.get_context("fork")
    read, write = context.Pipe(duplex=False)
    child = context.Process(target=_deliver, args=(write, fn, args, os.getpid()), daemon=True)
    child.start()
    write.close()
    try:
        if not read.poll(seconds):
            return False, None
        try:
            ok, value = read.recv()
        except EOFError:
            child.join()
            raise RuntimeError(f"the process computing it died (exit code "
                               f"{child.exitcode})") from None
        except Exception as exc:            # noqa: BLE001 - an outcome that does not unpickle
            raise RuntimeError(f"the outcome could not be read back: {exc}") from None
    finally:
        if child.is_alive():
            child.kill()
        child.join()
        read.close()
    if not ok:
        raise value
    return True, value


#: The outcome :meth:`WorkerPool._run` gives a task lost to a broken pool.
_LOST = object()


class WorkerDied:
    """The outcome of a task whose worker process died while running it, also when it was run
    again alone (killed, out of memory, a crash in C): never a result of the task."""

    def __init__(self, task: Any) -> None:
        self.task = task

    def __repr__(self) -> str:
        return f"WorkerDied({self.task!r})"


class WorkerPool:
    """``workers`` forked local processes (:func:`worker_setup`), as a context manager; one
    process (``workers`` 1) runs the tasks here, in order, with nothing forked.

    A worker that dies takes the pool down (``BrokenProcessPool``): :meth:`each` then runs the
    tasks not finished again, split into single ones, one at a time on a new single worker, so
    that the one running when a worker dies again is known: it comes out as a
    :class:`WorkerDied`, never as a result and never dropped. A pool left by an exception
    (Ctrl-C, a stop) ends its workers at once; what the caller kept of the finished tasks is
    its own.
    """

    def __init__(self, workers: int) -> None:
        self.workers = max(1, int(workers))
        self._executor: ProcessPoolExecutor | None = None
        self._before: set[int] = set()

    def __enter__(self) -> "WorkerPool":
        self._before = {p.pid for p in multiprocessing.active_children() if p.pid}
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if kind is None:
            self._close(wait=True)
        else:
            self._abort()

    def _pool(self, workers: int) -> ProcessPoolExecutor:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(
                workers, mp_context=multiprocessing.get_context("fork"), **pool_options())
        return self._executor

    def _close(self, wait: bool) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=wait, cancel_futures=True)
            self._executor = None

    def _abort(self) -> None:
        """End this pool's workers at once (not other children of this process)."""
        for child in multiprocessing.active_children():
            if child.pid not in self._before:
                child.terminate()
        self._close(wait=False)

    def _run(self, fn: Callable[[Any], Any], tasks: list[Any], workers: int
             ) -> Iterator[tuple[Any, Any]]:
        """(task, outcome) as each finishes; then each task lost to a broken pool with the
        outcome ``_LOST``, in the order the tasks were given."""
        pool = self._pool(workers)
        futures: dict[Future[Any], int] = {pool.submit(fn, task): k
                                           for k, task in enumerate(tasks)}
        lost: list[int] = []
        for future in as_completed(futures):
            try:
                outcome = future.result()
            except BrokenProcessPool:
                lost.append(futures[future])
                continue
            yield tasks[futures[future]], outcome
        if lost:
            self._close(wait=True)                     # a broken pool is not used again
        for k in sorted(lost):
            yield tasks[k], _LOST

    def chunks(self, items: list[Any], most: int = 16) -> list[list[Any]]:
        """``items`` in chunks for the workers: about eight per worker, at most ``most`` items
        each (fewer calls across processes, and a stop or a dead worker loses little)."""
        size = max(1, min(most, len(items) // (8 * self.workers)))
        return [items[k:k + size] for k in range(0, len(items), size)]

    def each(self, fn: Callable[[Any], Any], tasks: Iterable[Any],
             split: Callable[[Any], list[Any]] | None = None,
             what: str = "tasks") -> Iterator[tuple[Any, Any]]:
        """``(task, fn(task))`` for each of ``tasks`` as it finishes (``fn`` and the tasks are
        sent to the workers by pickling). Where a worker died, one warning line names the
        ``what`` run again; ``split(task)`` gives the single tasks a lost one is run again as
        (default: itself), and a single one whose worker dies again gives
        ``(single, WorkerDied(single))``."""
        tasks = list(tasks)
        if self.workers == 1:
            for task in tasks:
                yield task, fn(task)
            return
        lost = []
        for task, outcome in self._run(fn, tasks, self.workers):
            if outcome is _LOST:
                lost.append(task)
            else:
                yield task, outcome
        singles = [one for task in lost for one in (split(task) if split else [task])]
        if singles:
            sys.stderr.write(f"pvs-verify: warning: a worker process died; the {len(singles)} "
                             f"{what} not finished are run again one at a time (one whose "
                             "worker dies again is an error)\n")
        while singles:
            again = []
            for task, outcome in self._run(fn, singles, 1):
                if outcome is _LOST:
                    again.append(task)
                else:
                    yield task, outcome
            if not again:
                break
            yield again[0], WorkerDied(again[0])     # one worker, in order: it died on this one
            singles = again[1:]
