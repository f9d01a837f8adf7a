"""How long work stops: one request, set by whoever owns the process's signals (the command
line installs the handlers for SIGINT and SIGTERM, :func:`pvs_verify.cli.main`; library code
never installs one), and read by the work between its steps; :class:`Stopped` says how much was
done and where it is kept.

A stop arrives in the work as a ``KeyboardInterrupt`` (the handler raises one, as Ctrl-C does);
C code may turn it into another exception on its way up, so the request is kept apart:
:func:`stop_requested` still says that the exception was the stop.
"""

import threading

__all__ = ["Stopped", "request_stop", "stop_requested", "clear_stop", "stop_if_requested"]

_requested = threading.Event()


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


def stop_if_requested(done: int, n: int, journal: str | None, unit: str = "steps") -> None:
    """:class:`Stopped` if a stop was asked for: work calls it between two steps, so that
    nothing new starts once a stop is asked."""
    if _requested.is_set():
        raise Stopped(done, n, journal, unit)
