"""The cache of what pvs-verify builds once per machine (compiled integrators and sampled loops,
the casadi Functions derived from the sympy model): where it lives, what keys its entries, and
how an entry is checked before it is used.

Where: ``$PVS_VERIFY_CACHE``, else the user cache folder of the platform (``platformdirs``:
``$XDG_CACHE_HOME/pvs-verify``, by default ``~/.cache/pvs-verify`` on Linux). The platform folder
and the temporary fallback are used only when each is a real directory (not a symbolic link)
owned by the user and writable by nobody else; otherwise a fresh private folder
(``mkdtemp``, mode 0700) is used for this process, with a one-line note that everything compiles
again. A ``$PVS_VERIFY_CACHE`` that others may write is used (a shared cache is a documented
use) with a one-line warning. A folder that cannot be written is replaced by the fallback, with a
note: the run is slower, never wrong.

Keys: every entry is named by :func:`key`, a hash of every file of the packages that ship
(:data:`SOURCE_PACKAGES`, whatever their layout: no file is listed by hand), the versions of
Python and of the libraries that generate code, and the entry's own parts (structure, compiler,
flags, processor). Any change to anything that could reach an entry gives it another name.

Checks: :func:`load_entry` loads an entry only if its content matches the digest sealed beside
it (``<entry>.sha256``) once its build had succeeded, and the loader checks that the entry
identifies itself by its key. An entry that fails either check, or fails to load, is built once
more; one that fails again is an :class:`EntryError`.
"""

import atexit
import contextlib
import fcntl
import functools
import hashlib
import importlib.metadata
import importlib.util
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, TypeVar

import platformdirs

from .atomic import write_text

_T = TypeVar("_T")

__all__ = ["root", "folder", "digest", "key", "source_digest", "source_files", "load_entry",
           "seal", "sealed", "private_copy", "EntryError", "Unusable", "SOURCE_PACKAGES",
           "contents", "clear", "KINDS"]

#: The top-level packages whose every file keys the cache, each wherever it is installed.
SOURCE_PACKAGES = ("pvs_verify", "derivations")
#: Libraries whose version changes what is generated or stored.
_VERSIONED = ("casadi", "sympy", "mpmath", "numpy", "scipy")
#: The folders of the cache root that hold entries (what ``pvs-verify cache --clear`` empties).
KINDS = ("native", "sampled", "functions", "derived", "verdicts", "ceiling", "linear")


class EntryError(RuntimeError):
    """A cache entry that failed its check or its load, was built again, and failed again."""


class Unusable(Exception):
    """Raised by an entry's loader: the file loads but is not the entry asked for."""


def _private(path):
    """Whether ``path`` is a real directory owned by this user that nobody else may write."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return (stat.S_ISDIR(st.st_mode) and st.st_uid == os.getuid()
            and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def _writable(path):
    try:
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".probe-"):
            pass
    except OSError:
        return False
    return True


def _note(text):
    sys.stderr.write(f"pvs-verify: {text}\n")


@functools.cache
def _root(variable, xdg_cache_home, home):
    """The cache root for these values of the variables that choose it (computed once each)."""
    if variable:
        configured = Path(variable)
        if _writable(configured):
            if not _private(configured):
                _note(f"warning: cache folder {configured} (PVS_VERIFY_CACHE) can be written by "
                      "others: anyone who can write it can change what pvs-verify runs")
            return configured
        reason = "is not writable"
    else:
        configured = Path(platformdirs.user_cache_dir("pvs-verify"))
        writable = _writable(configured)
        if writable and _private(configured):
            return configured
        reason = ("is not writable" if not writable else
                  "is not a private folder of this user (a link, another owner, or writable "
                  "by others)")
    fallback = Path(tempfile.gettempdir()) / f"pvs-verify-cache-{os.getuid()}"
    if _writable(fallback) and _private(fallback):
        _note(f"note: cache folder {configured} {reason}; using {fallback} (set "
              "PVS_VERIFY_CACHE to choose another)")
        return fallback
    fresh = Path(tempfile.mkdtemp(prefix="pvs-verify-cache-"))
    creator = os.getpid()                 # forked workers share it; its maker removes it
    atexit.register(lambda: os.getpid() == creator and shutil.rmtree(fresh, ignore_errors=True))
    _note(f"note: cache folder {configured} {reason}, and {fallback} is not a private folder of "
          f"this user; using {fresh} for this run, so everything compiles again (set "
          "PVS_VERIFY_CACHE to choose another)")
    return fresh


def root() -> Path:
    """The cache root in use (the configured one, or a fallback)."""
    env = os.environ
    return _root(env.get("PVS_VERIFY_CACHE"), env.get("XDG_CACHE_HOME"), env.get("HOME"))


def folder(kind: str) -> Path:
    """``<cache root>/<kind>``, created (private) if missing."""
    path = root() / kind
    path.mkdir(parents=True, exist_ok=True, mode=0o700)
    return path


def digest(*parts: str) -> str:
    """Short hash of the strings ``parts`` (a cache entry's name)."""
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()[:20]


def _package_roots() -> list[Path]:
    """The folders of :data:`SOURCE_PACKAGES`, each where Python imports it from (found
    without importing it: ``derivations`` may be installed apart from this package)."""
    roots = []
    for name in SOURCE_PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.origin:
            raise RuntimeError(f"the package {name} is not installed: reinstall pvs-verify")
        roots.append(Path(spec.origin).resolve().parent)
    return roots


def source_files(roots: Iterable[Path] | None = None) -> list[tuple[str, Path]]:
    """Every file of the packages in ``roots`` (default: the installed ones), as (name relative
    to its package's parent, path), sorted; compiled bytecode and hidden files left out."""
    files = []
    for top in roots or _package_roots():
        for path in top.rglob("*"):
            rel = path.relative_to(top.parent)
            if (path.is_file() and "__pycache__" not in rel.parts and path.suffix != ".pyc"
                    and not any(part.startswith(".") for part in rel.parts)):
                files.append((rel.as_posix(), path))
    return sorted(set(files))


def _versions():
    out = [sys.version]
    for name in _VERSIONED:
        try:
            out.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            out.append(f"{name} absent")
    return out


def source_digest(roots: Iterable[Path] | None = None) -> str:
    """Hash of every file of the packages (:func:`source_files`), their names, and the versions
    of Python, casadi, sympy, mpmath, numpy and scipy: what every cache key starts from.
    Computed once per process for the installed packages."""
    if roots is None:
        return _installed_digest()
    h = hashlib.sha256()
    for name, path in source_files(roots):
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    for line in _versions():
        h.update(line.encode() + b"\0")
    return h.hexdigest()


@functools.cache
def _installed_digest() -> str:
    return source_digest(_package_roots())


def key(*parts: object) -> str:
    """The key of a cache entry: :func:`source_digest` and the entry's own ``parts``."""
    return digest(source_digest(), *map(str, parts))


def _seal_path(path):
    return Path(f"{path}.sha256")


def _file_digest(path):
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def seal(path: str | os.PathLike[str], entry_key: str) -> None:
    """Write, atomically, the digest of the built entry ``path`` and its key beside it."""
    write_text(str(_seal_path(path)), f"{_file_digest(path)} {entry_key}\n")


def sealed(path: str | os.PathLike[str], entry_key: str) -> str | None:
    """None if ``path`` matches the digest sealed beside it for ``entry_key``, else why not."""
    try:
        text = _seal_path(path).read_text(encoding="utf-8").split()
    except (OSError, UnicodeDecodeError):
        return "no digest beside it"
    if len(text) != 2 or text[1] != entry_key:
        return "its digest is of another entry"
    try:
        if _file_digest(path) != text[0]:
            return "its content does not match its digest"
    except OSError as exc:
        return f"it cannot be read ({exc.strerror})"
    return None


@contextlib.contextmanager
def _building(path):
    """One builder of ``path`` at a time on this machine (others wait, then find it built)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    # Read-only is enough for flock, so a shared cache's lock made by another user works too.
    fd = os.open(f"{path}.lock", os.O_RDONLY | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)                                  # releases the lock


_LOAD_ERRORS = (OSError, ValueError, RuntimeError, TypeError, KeyError, Unusable)


def load_entry(path: Path, entry_key: str, build: Callable[[Path], object],
               load: Callable[[Path, bool], _T]) -> _T:
    """The cache entry ``path`` loaded by ``load(path, fresh)``.

    Parameters
    ----------
    path : Path
        The entry's file, named with ``entry_key``.
    entry_key : str
        :func:`key` of the entry; sealed beside it, and what ``load`` checks the entry names.
    build : callable
        ``build(path)`` writes the entry (atomically); its own errors (a compiler that fails)
        propagate.
    load : callable
        ``load(path, fresh)`` returns the loaded entry or raises (``Unusable``, ``OSError``,
        ``ValueError``, ``RuntimeError``); ``fresh`` is True when an earlier attempt of this
        process may have loaded a file of that name (a shared library is then loaded from a
        :func:`private_copy`, since the dynamic loader returns what it loaded before).

    Returns
    -------
    The loaded entry. An entry that is missing is built; one that fails its check or its load
    is built again once, with a one-line note; one that fails again raises :class:`EntryError`.
    """
    problem, tried = None, False
    if path.exists():
        problem = sealed(path, entry_key)
        if problem is None:
            tried = True
            try:
                return load(path, False)
            except _LOAD_ERRORS as exc:
                problem = f"it does not load ({_first_line(exc)})"
    with _building(path):
        if not tried and path.exists() and sealed(path, entry_key) is None:
            tried = True                    # built meanwhile by another process, or sealed
            try:                            # between our check and its seal
                return load(path, False)
            except _LOAD_ERRORS as exc:
                problem = f"it does not load ({_first_line(exc)})"
        if problem is not None:
            _note(f"note: cache entry {path} was not used: {problem}; building it again")
        build(path)
        seal(path, entry_key)
    again = sealed(path, entry_key)
    if again is not None:
        raise EntryError(f"cache entry {path}, built again, fails its check: {again}")
    try:
        return load(path, tried)
    except _LOAD_ERRORS as exc:
        raise EntryError(f"cache entry {path}, built again, does not load: "
                         f"{_first_line(exc)}") from None


def _first_line(exc):
    return (str(exc).splitlines() or [type(exc).__name__])[0]


def private_copy(path: str | os.PathLike[str]) -> Path:
    """A copy of ``path`` under a fresh name in a new folder beside it, in the cache folder
    (for a shared library the dynamic loader must load anew; the cache folder is known to
    allow loading, where a temporary folder may not); the caller removes the folder once the
    copy is loaded."""
    folder_ = tempfile.mkdtemp(prefix=".load-", dir=Path(path).parent)
    copy = Path(folder_) / Path(path).name
    try:
        shutil.copyfile(path, copy)
    except BaseException:
        shutil.rmtree(folder_, ignore_errors=True)
        raise
    return copy


def contents() -> dict[str, tuple[int, int]]:
    """{kind: (entries, bytes)} of the cache root's entry folders (seals and locks not counted
    as entries, their bytes counted)."""
    out = {}
    for kind in KINDS:
        entries = size = 0
        base = root() / kind
        if base.is_dir():
            for path in base.iterdir():
                try:
                    if path.is_file():
                        size += path.stat().st_size
                        entries += path.suffix not in (".sha256", ".lock", ".c")
                    elif path.is_dir():               # an entry that is a folder (a journal)
                        size += sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
                        entries += 1
                except FileNotFoundError:
                    continue                     # removed meanwhile by another process
        out[kind] = (entries, size)
    return out


def clear() -> int:
    """Remove every entry folder of the cache root; returns the bytes freed."""
    freed = sum(size for _, size in contents().values())
    for kind in KINDS:
        shutil.rmtree(root() / kind, ignore_errors=True)
    return freed
