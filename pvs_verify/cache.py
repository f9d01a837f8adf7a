"""The cache folder for what pvs-verify builds once per machine (compiled integrators, the
casadi Functions derived from the sympy model): ``$PVS_VERIFY_CACHE``, else the user cache folder
of the platform (``platformdirs``: ``$XDG_CACHE_HOME/pvs-verify``, by default
``~/.cache/pvs-verify`` on Linux). Every entry is named by the hash of everything it was built
from, so a changed source never loads a stale entry.

A cache folder that cannot be written (read-only, or not a folder) is replaced by one under the
system's temporary folder, with a one-line note on stderr: the run is slower, never wrong.
"""

import functools
import hashlib
import os
import sys
import tempfile
from pathlib import Path

import platformdirs

__all__ = ["root", "folder", "digest"]


def _writable(path):
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError:
        return False
    return True


@functools.cache
def _root(variable, xdg_cache_home, home):
    """The cache root for these values of the variables that choose it (computed once each)."""
    configured = Path(variable or platformdirs.user_cache_dir("pvs-verify"))
    if _writable(configured):
        return configured
    fallback = Path(tempfile.gettempdir()) / f"pvs-verify-cache-{os.getuid()}"
    if not _writable(fallback):
        raise OSError(f"no writable cache folder: neither {configured} nor {fallback}")
    sys.stderr.write(f"pvs-verify: note: cache folder {configured} is not writable; using "
                     f"{fallback} (set PVS_VERIFY_CACHE to choose another)\n")
    return fallback


def root():
    """The cache root in use (the configured one, or the temporary fallback)."""
    env = os.environ
    return _root(env.get("PVS_VERIFY_CACHE"), env.get("XDG_CACHE_HOME"), env.get("HOME"))


def folder(kind):
    """``<cache root>/<kind>``, created if missing."""
    path = root() / kind
    path.mkdir(parents=True, exist_ok=True)
    return path


def digest(*parts):
    """Short hash of the strings ``parts`` (a cache entry's name)."""
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]
