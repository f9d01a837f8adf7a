"""The keeper of the derivation's costly expressions (:mod:`derivations.kept`): each one in the
cache folder (``derived/``), pickled, keyed by its name, every file of the packages and the
versions of Python, sympy, mpmath and the rest (:func:`pvs_verify.runtime.cache.key`), and
used again only where its content matches the digest sealed beside it and it reads as a sympy
expression; otherwise it is derived again once, with a note (:func:`cache.load_entry`).

The image Jacobian J of (12), (16) takes about 9 s of sympy in every process that forms a
controller's v_xi = J^T K xi~ (a repair, a user's controller, ``symbolic --variant``); kept,
it reads in milliseconds.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from pathlib import Path

from . import cache
from .atomic import atomic_path

__all__ = ["keep", "install"]


def keep(name: str, derive: Callable[[], object]) -> object:
    """The expression ``name``, read from the cache, or ``derive()``-d and kept there."""
    entry_key = cache.key("derived", name)
    path = cache.folder("derived") / f"{name}_{entry_key}.pickle"

    def build(target: Path) -> None:
        data = pickle.dumps(derive(), protocol=pickle.HIGHEST_PROTOCOL)
        with atomic_path(target) as tmp, open(tmp, "wb") as fh:
            fh.write(data)

    def load(source: Path, fresh: bool) -> object:
        import sympy as sp

        try:
            value = pickle.loads(source.read_bytes())
        except Exception as exc:          # noqa: BLE001 - any unreadable pickle is rebuilt
            raise cache.Unusable(f"it does not unpickle ({type(exc).__name__})") from None
        if not isinstance(value, (sp.Basic, sp.MatrixBase)):
            raise cache.Unusable(f"it holds a {type(value).__name__}, not a sympy expression")
        return value

    return cache.load_entry(path, entry_key, build, load)


def install() -> None:
    """Make :func:`keep` the keeper of :mod:`derivations.kept`."""
    from derivations.kept import install_keeper

    install_keeper(keep)
