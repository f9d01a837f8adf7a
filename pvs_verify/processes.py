"""Local worker processes (the sweep's and the repair's pools): each leaves Ctrl-C to its
parent, ends quietly on SIGTERM, and never outlives its parent. On Linux the kernel kills a
worker when its parent dies, however it dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``); elsewhere a
thread in each worker ends it within a second of its parent's death."""

import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["worker_setup", "pool_options"]

#: prctl's option that names the signal a process gets when its parent dies (linux/prctl.h).
_PR_SET_PDEATHSIG = 1


def _end_when_orphaned(parent):
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


def worker_setup(parent):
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


def pool_options():
    """Keyword arguments of ``ProcessPoolExecutor`` for workers set up by
    :func:`worker_setup`."""
    return {"initializer": worker_setup, "initargs": (os.getpid(),)}
