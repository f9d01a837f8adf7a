"""Costly derived expressions, kept between processes where a keeper is installed.

This package keeps nothing on disk by itself: a function decorated with :func:`kept` (it takes
no arguments) is computed once per process, like ``functools.cache``. Where a *keeper* is
installed (:func:`install_keeper`), the first call of the process asks it instead, by the
function's qualified name and with the function to compute it: the keeper returns the result
from a store of its own, or computes it and stores it. ``pvs_verify`` installs its cache (an
entry keyed by every file of both packages and the versions of Python, sympy, mpmath and the
rest, checked against its digest when read: :mod:`pvs_verify.runtime.derived`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

__all__ = ["kept", "install_keeper", "Keeper"]

_T = TypeVar("_T")

#: A keeper: (qualified name, function) -> the function's result.
Keeper = Callable[[str, Callable[[], object]], object]

_keeper: list[Keeper | None] = [None]


def install_keeper(keeper: Keeper | None) -> Keeper | None:
    """Install ``keeper`` (None: none, every process derives) for the :func:`kept` functions
    not yet called in this process; returns the one it replaces."""
    previous, _keeper[0] = _keeper[0], keeper
    return previous


def kept(fn: Callable[[], _T]) -> Callable[[], _T]:
    """``fn`` computed once per process, through the installed keeper where there is one."""
    name = f"{fn.__module__}.{fn.__qualname__}"

    @functools.cache
    @functools.wraps(fn)
    def once() -> _T:
        keeper = _keeper[0]
        return fn() if keeper is None else keeper(name, fn)  # type: ignore[return-value]

    return once
