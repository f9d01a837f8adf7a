"""The cache folder for what pvs-verify builds once per machine (compiled integrators, the
casadi Functions derived from the sympy model): ``$PVS_VERIFY_CACHE``, else
``~/.cache/pvs-verify``. Every entry is named by the hash of everything it was built from, so a
changed source never loads a stale entry."""

import hashlib
import os
from pathlib import Path

__all__ = ["folder", "digest"]


def folder(kind):
    """``<cache root>/<kind>``, created if missing."""
    root = os.environ.get("PVS_VERIFY_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "pvs-verify")
    path = Path(root) / kind
    path.mkdir(parents=True, exist_ok=True)
    return path


def digest(*parts):
    """Short hash of the strings ``parts`` (a cache entry's name)."""
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]
