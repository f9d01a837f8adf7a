"""How long work stops: one request, set by whoever owns the process's signals (the command
line installs the handlers for SIGINT and SIGTERM, :func:`pvs_verify.cli.main`; library code
never installs one), and read by the work between its steps; :class:`Stopped` says how much was
done and where it is kept.

A stop arrives in the work as a ``KeyboardInterrupt`` (the handler raises one, as Ctrl-C does);
C code may turn it into another exception on its way up, so the request is kept apart:
:func:`stop_requested` still says that the exception was the stop. A step that must not be cut
in two (a journal line written and counted, :func:`held`) keeps a stop that arrives inside it
for its end: the handler asks :func:`deferred` first.
"""

import contextlib
import threading
from collections.abc import Iterator

__all__ = ["Stopped", "request_stop", "stop_requested", "clear_stop", "stop_if_requested",
           "held", "deferred"]

_requested = threading.Event()
# The depth of held() steps (the main thread's: signal handlers run there), and whether a stop
# arrived inside one.
_hold = {"depth": 0, "deferred": False}


class Stopped(Exception):
    """Long work stopped on request (SIGINT, SIGTERM, Ctrl-C): ``done`` of ``n`` ``unit``
    finished and journaled in ``journal`` (None: nothing journaled)."""

    def __init__(self, done: int, n: int, journal: str | None, unit: str = "steps") -> None:
        super().__init__(f"{done} of {n} {unit} done")
        self.done, self.n, self.journal, self.unit = done, n, journal, unit


def request_stop() -> None:
    """Ask the work running in this process to stop (a signal handler calls it)."""
    _requested.set()


def stop_requested() -> bool:
    """Whether a stop was asked for since the last :func:`clear_stop`."""
    return _requested.is_set()


def clear_stop() -> None:
    """Forget an earlier request (a command clears it before its work starts)."""
    _requested.clear()
    _hold["deferred"] = False


def stop_if_requested(done: int, n: int, journal: str | None, unit: str = "steps") -> None:
    """:class:`Stopped` if a stop was asked for: work calls it between two steps, so that
    nothing new starts once a stop is asked."""
    if _requested.is_set():
        raise Stopped(done, n, journal, unit)


@contextlib.contextmanager
def held() -> Iterator[None]:
    """A step that a stop must not cut in two: a stop whose handler asks :func:`deferred`
    inside it arrives as the ``KeyboardInterrupt`` it would have been once the step ends (the
    step's own exceptions go first)."""
    if threading.current_thread() is not threading.main_thread():
        yield                          # signal handlers run in the main thread only
        return
    _hold["depth"] += 1
    try:
        yield
    finally:
        _hold["depth"] -= 1
        stop = _hold["depth"] == 0 and _hold["deferred"]
        if stop:
            _hold["deferred"] = False  # kept in the request: stop_requested() still says it
    if stop:
        raise KeyboardInterrupt


def deferred() -> bool:
    """For a signal handler, after :func:`request_stop`: True if a :func:`held` step is running
    (the stop is kept for its end: the handler returns), False if the stop can arrive now."""
    if _hold["depth"]:
        _hold["deferred"] = True
        return True
    return False
