"""Local worker processes (the sweep's and the repair's pools, and work run under a time
budget, :func:`within`): each leaves Ctrl-C to its parent, ends quietly on SIGTERM, and never
outlives its parent. On Linux the kernel kills a
worker when its parent dies, however it dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``); elsewhere a
thread in each worker ends it within a second of its parent's death."""

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

__all__ = ["worker_setup", "pool_options", "within"]

#: prctl's option that names the signal a process gets when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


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
