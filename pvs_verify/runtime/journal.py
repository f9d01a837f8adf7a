"""Journals of long work, and the output folder they live in.

A :class:`Journal` holds the finished steps of long work (a sweep's scenarios, a repair's
candidates and runs, a report's checks), one JSON line each, after a first line of metadata
that says what the work is. Each line is written whole and flushed, so interrupted work keeps
every finished step and ``--resume`` continues it. What is finished is never discarded or
mixed:

- a journal is never started over an existing one (:class:`JournalExists`); the command line
  refuses to run where ``--out`` holds one unless ``--resume`` or ``--overwrite`` is given
  (:func:`workspace`);
- one writer per folder at a time: :func:`workspace` holds a lock on the folder
  (``.pvs-verify.lock``, released when the process ends, however it ends); a second writer is
  :class:`FolderBusy`, naming the holder's pid;
- lines that cannot be decoded, are not records, or that the work does not accept (an index
  out of range) are skipped and counted in one warning line: never a crash, never a step;
- an append that fails (a full disk) takes back what it wrote, so the journal stays readable to
  its last whole line, and raises :class:`JournalWriteError`.
"""

import contextlib
import errno
import fcntl
import glob
import json
import os
import sys
from collections.abc import Callable, Iterable, Iterator
from typing import Any, overload

from . import stopping

__all__ = ["Journal", "JournalError", "JournalExists", "JournalWriteError", "FolderBusy",
           "JOURNAL", "LOCK", "WHERE", "open_journal", "workspace", "journals_in", "is_number"]

JOURNAL = "journal.jsonl"
#: The lock file of an output folder being written.
LOCK = ".pvs-verify.lock"
#: How deep under an output folder its command writes journals (repair: <structure>/search/).
_DEPTH = 3


class JournalError(ValueError):
    """A journal that cannot be resumed (missing, unreadable, or made by other work)."""


class JournalExists(JournalError):
    """A journal where new work would start: finished work that would be lost."""


class FolderBusy(JournalError):
    """An output folder that another process is writing."""


class JournalWriteError(OSError):
    """A journal line that could not be written (the disk is full, say); the journal holds the
    work up to its last whole line."""


def is_number(value: object) -> bool:
    """Whether a journal field is a number (JSON's: an int or a float, not a bool)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_index(value):
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


class Journal:
    """The finished steps of one piece of long work (see the module's text)."""

    def __init__(self, path: str, meta: dict[str, Any], records: dict[int, dict[str, Any]],
                 skipped: int = 0) -> None:
        self.path, self.meta, self.records, self.skipped = path, meta, records, skipped
        self._fd: int | None = None
        self._cut = 0                  # bytes after the last newline, taken off before appending

    @classmethod
    def start(cls, out_dir: str | os.PathLike[str], meta: dict[str, Any]) -> "Journal":
        """A new journal in ``out_dir`` holding ``meta``; :class:`JournalExists` if there is
        one already."""
        os.makedirs(out_dir, exist_ok=True)
        path = os.path.join(out_dir, JOURNAL)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_APPEND, 0o666)
        except FileExistsError:
            raise JournalExists(f"{path} holds finished work; resume it, or remove it to start "
                                "again") from None
        journal = cls(path, meta, {})
        journal._fd = fd
        try:
            journal._write(json.dumps(meta) + "\n")
        except BaseException:                # no journal without its first line is left
            journal.close()
            with contextlib.suppress(OSError):
                os.unlink(path)
            raise
        return journal

    @staticmethod
    def _lines(out_dir, whole):
        """(path, meta, lines after the first) of the journal in ``out_dir`` (``whole``
        False: the first line alone)."""
        path = os.path.join(out_dir, JOURNAL)
        try:
            with open(path, "rb") as fh:
                lines = fh.read().split(b"\n") if whole else [fh.readline()]
        except OSError as exc:
            raise JournalError(f"nothing to resume in {out_dir} ({exc.strerror})") from None
        try:
            meta = json.loads(lines[0].decode("utf-8"))
        except (ValueError, RecursionError):
            meta = None
        if not isinstance(meta, dict) or not str(meta.get("kind", "")).startswith("pvs-verify"):
            raise JournalError(f"{path} is not a pvs-verify journal")
        return path, meta, lines[1:]

    @classmethod
    def read_meta(cls, out_dir: str | os.PathLike[str]) -> dict[str, Any]:
        """The first line of the journal in ``out_dir``: what its work is."""
        return cls._lines(out_dir, False)[1]

    @classmethod
    def read(cls, out_dir: str | os.PathLike[str],
             accept: Callable[[dict[str, Any]], bool] | None = None,
             warn: bool = True) -> "Journal":
        """The journal in ``out_dir``; ``accept(record)`` says whether a record (a dict with
        an ``index`` >= 0) belongs to this work. Lines that are not such records are skipped
        and counted (:attr:`skipped`), with ``warn`` in one warning line on stderr."""
        path, meta, body = cls._lines(out_dir, True)
        cut = 0
        if body and body[-1] != b"":
            cut = len(body[-1])                        # a last line cut by a crash
        body = body[:-1] if body else body             # what follows the last newline
        records, skipped = {}, int(cut > 0)
        for line in body:
            try:
                record = json.loads(line.decode("utf-8"))
                ok = (isinstance(record, dict) and _is_index(record.get("index"))
                      and (accept is None or accept(record)))
            except (ValueError, KeyError, TypeError, IndexError, RecursionError):
                ok = False
            if not ok:
                skipped += 1
                continue
            records[record["index"]] = record
        if skipped and warn:
            sys.stderr.write(f"pvs-verify: warning: {path}: {skipped} line"
                             f"{'s' * (skipped != 1)} skipped (not UTF-8, not a record of this "
                             "work, or cut by a crash); their work is done again\n")
        journal = cls(path, meta, records, skipped)
        journal._cut = cut
        return journal

    def _write(self, text):
        data = text.encode("utf-8")
        size = os.fstat(self._fd).st_size
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(self._fd, view):]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, size)           # no half line left behind
            raise JournalWriteError(exc.errno, f"cannot write the journal {self.path} "
                                    f"({exc.strerror}); it keeps the work finished before")

    def append(self, record: dict[str, Any]) -> None:
        """Add one finished step: one line written whole to the system, so that it survives
        the process being stopped or killed at any moment, and counted in :attr:`records`
        with it (a stop waits for both: :func:`pvs_verify.runtime.stopping.held`)."""
        with stopping.held():
            self._append(record)

    def _append(self, record):
        if self._fd is None:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
            if self._cut:                  # the cut line goes, so the next one starts whole
                os.ftruncate(self._fd, os.fstat(self._fd).st_size - self._cut)
                self._cut = 0
        self._write(json.dumps(record) + "\n")
        self.records[record["index"]] = record

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


@overload
def open_journal(folder: None, meta: dict[str, Any], resume: bool, what: str,
                 accept: Callable[[dict[str, Any]], bool] | None = None) -> None: ...
@overload
def open_journal(folder: str | os.PathLike[str], meta: dict[str, Any], resume: bool, what: str,
                 accept: Callable[[dict[str, Any]], bool] | None = None) -> Journal: ...
def open_journal(folder: str | os.PathLike[str] | None, meta: dict[str, Any], resume: bool,
                 what: str,
                 accept: Callable[[dict[str, Any]], bool] | None = None) -> Journal | None:
    """A :class:`Journal` in ``folder`` (None: none): continued with ``resume`` when it holds
    the same work (every key of ``meta`` equal), else started (:class:`JournalExists` where
    one is there); ``what`` names the work in the error when the journal holds another;
    ``accept`` as in :meth:`Journal.read`."""
    if folder is None:
        return None
    if resume and os.path.exists(os.path.join(folder, JOURNAL)):
        held = Journal.read_meta(folder)
        if {k: held.get(k) for k in meta} != meta:
            raise JournalError(f"{os.path.join(folder, JOURNAL)} holds other work than this "
                               f"{what}")
        return Journal.read(folder, accept)
    return Journal.start(folder, meta)


#: Where each command writes its journals under its --out folder.
WHERE = {"sweep": (".",), "report": ("work",),
         "repair": ("search", "robustness", "performance", "*/search", "*/robustness",
                    "*/performance")}


def journals_in(out_dir: str | os.PathLike[str], where: Iterable[str] = (".",)) -> list[str]:
    """The journals in the folders ``where`` (patterns relative to ``out_dir``, as in
    :data:`WHERE`), sorted: pvs-verify journals, and files of that name cut before their first
    line was whole (a crash at their start)."""
    found = set()
    for pattern in where:
        full = os.path.join(glob.escape(str(out_dir)), pattern, JOURNAL)
        for path in glob.glob(full):
            try:
                with open(path, "rb") as fh:
                    line = fh.readline()
                first = json.loads(line.decode("utf-8")) if line.endswith(b"\n") else None
            except OSError:
                continue
            except (ValueError, RecursionError):
                continue                                   # not one of ours
            if first is None or (isinstance(first, dict)
                                 and str(first.get("kind", "")).startswith("pvs-verify")):
                found.add(os.path.normpath(path))
    return sorted(found)


@contextlib.contextmanager
def _lock(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, LOCK)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise FolderBusy(f"{out_dir} is being written by another pvs-verify process "
                             f"(pid {holder}); wait for it to finish, or choose another "
                             "folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)                                   # releases the lock


@contextlib.contextmanager
def workspace(out_dir: str | os.PathLike[str], resume: bool, overwrite: bool,
              resume_flag: str = "--resume", where: Iterable[str] = (".",)) -> Iterator[None]:

    """Hold ``out_dir`` for one command's long work: locked against a second writer
    (:class:`FolderBusy`), and refused (:class:`JournalExists`) where it holds journals of
    finished work unless ``resume`` (continue them) or ``overwrite`` (remove them first: the
    one explicit way to discard work) is given. ``resume_flag`` is how the error names the
    way to continue; ``where``: the folders the command writes journals in
    (:data:`WHERE`)."""
    if resume and overwrite:
        raise JournalError("--overwrite discards the work that --resume would continue: give "
                           "one of them")
    with _lock(out_dir):
        found = journals_in(out_dir, where)
        if found and not (resume or overwrite):
            steps = sum(_lines(p) for p in found)
            where = ", ".join(os.path.relpath(p, out_dir) for p in found)
            raise JournalExists(f"{out_dir} holds finished work ({where}: {steps} steps); "
                                f"continue it with {resume_flag}, or discard it with "
                                "--overwrite")
        if overwrite:
            for path in found:
                os.unlink(path)
        yield


def _lines(path):
    try:
        with open(path, "rb") as fh:
            return max(0, sum(1 for _ in fh) - 1)
    except OSError:
        return 0
