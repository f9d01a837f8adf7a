"""Finished work is never discarded or mixed: a folder holding a journal is refused without
--resume or --overwrite, one writer per folder, bad journal lines skipped and counted, a failed
append leaves the journal whole, no worker outlives its parent, and a worker that dies is said."""

import errno
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from pvs_verify.runtime import journal as jmod
from pvs_verify.cli import main
from pvs_verify.runtime.journal import Journal, JournalWriteError, workspace
from pvs_verify.studies.sweep import run_sweep

SWEEP = ["sweep", "--n", "3", "--seed", "2", "--duration", "3", "--workers", "1", "--id",
         "ineq.22"]


def _sweep(out, *extra):
    return main([*SWEEP, "--out", str(out), *extra], out=__import__("io").StringIO())


def _fake_journal(folder, kind="pvs-verify report"):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "journal.jsonl"
    path.write_text(json.dumps({"kind": kind}) + "\n" + json.dumps({"index": 0}) + "\n")
    return path


def _no_computing(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("computed before the folder was checked")
    import importlib

    for module, name in (("pvs_verify.studies.sweep", "run_sweep"), ("pvs_verify.studies.report", "make_report"),
                         ("pvs_verify.studies.repair", "repair")):
        monkeypatch.setattr(importlib.import_module(module), name, refuse)


@pytest.mark.parametrize("command, where", [
    (SWEEP, "."), (["report"], "work"), (["repair"], "search"), (["repair"], "robustness"),
    (["repair"], "performance"), (["repair"], "radial/search")])
def test_a_folder_holding_finished_work_is_refused_without_resume_or_overwrite(
        command, where, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    path = _fake_journal(out / where)
    before = path.read_bytes()
    _no_computing(monkeypatch)
    assert main([*command, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--resume" in err and "--overwrite" in err
    assert "holds finished work" in err and "1 steps" in err
    assert path.read_bytes() == before                        # nothing discarded


def test_a_sweep_run_again_keeps_its_journal_and_overwrite_starts_again(tmp_path, capsys):
    out = tmp_path / "sw"
    assert _sweep(out) in (0, 1, 3)
    journal = (out / "journal.jsonl").read_bytes()
    assert journal.count(b"\n") == 4
    assert _sweep(out) == 2
    assert f"pvs-verify sweep --resume {out}" in capsys.readouterr().err
    assert (out / "journal.jsonl").read_bytes() == journal
    assert _sweep(out, "--overwrite") in (0, 1, 3)
    assert (out / "journal.jsonl").read_bytes().count(b"\n") == 4
    assert main(["sweep", "--resume", str(out), "--overwrite"]) == 2   # one or the other
    assert "give one of them" in capsys.readouterr().err


def test_the_library_never_starts_a_journal_over_another(tmp_path):
    _fake_journal(tmp_path, "pvs-verify sweep")
    with pytest.raises(jmod.JournalExists):
        run_sweep(2, 0, ids=["ineq.22"], workers=1, out_dir=str(tmp_path), progress=None)
    assert (tmp_path / "journal.jsonl").read_text().count("\n") == 2


def test_a_second_writer_of_a_folder_is_refused_naming_the_holder(tmp_path, capsys):
    out = tmp_path / "busy"
    with workspace(str(out), False, False):
        assert _sweep(out) == 2
        err = capsys.readouterr().err
        assert f"pid {os.getpid()}" in err and err.count("\n") == 1
        assert main(["report", "--out", str(out)]) == 2
    assert _sweep(out) in (0, 1, 3)                            # released with its holder


def test_a_lock_is_released_when_its_holder_is_killed(tmp_path):
    out = tmp_path / "held"
    code = ("import sys, time; from pvs_verify.runtime.journal import workspace\n"
            f"with workspace({str(out)!r}, False, False):\n"
            "    print('held', flush=True); time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "held\n"
    with pytest.raises(jmod.FolderBusy, match=f"pid {proc.pid}"):
        with workspace(str(out), False, False):
            pass
    proc.kill()
    proc.wait()
    with workspace(str(out), False, False):
        pass


def _journal_with_bad_lines(out, n):
    """A finished sweep's journal, then lines that are not records of it."""
    assert run_sweep(n, 4, ids=["ineq.22"], workers=1, out_dir=str(out), progress=None)
    path = out / "journal.jsonl"
    lines = path.read_bytes().split(b"\n")[:-1]
    meta, records = lines[0], lines[1:]
    bad = [b"\xff\xfe not utf-8", b"{not json", b"[1, 2]", b'{"index": "2"}',
           b'{"index": -1, "error": null, "verdicts": []}',
           b'{"index": 3000, "error": null, "verdicts": []}',
           b'{"index": 1, "error": null, "verdicts": [["no.such.claim", "pass", 1, 0]]}',
           b'{"index": 1, "error": null, "verdicts": [["ineq.22", "great", 1, 0]]}',
           b'{"index": 0, "verdicts": []}']
    path.write_bytes(b"\n".join([meta, records[0], *bad]) + b"\n")
    return len(bad)


def test_journal_lines_that_are_not_records_are_skipped_counted_and_done_again(tmp_path,
                                                                             capsys):
    out = tmp_path / "bad"
    whole = run_sweep(3, 4, ids=["ineq.22"], workers=1, progress=None)
    n_bad = _journal_with_bad_lines(out, 3)
    capsys.readouterr()
    resumed = run_sweep(3, 4, ids=["ineq.22"], workers=1, out_dir=str(out), resume=True,
                        progress=None)
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and f"{n_bad} lines skipped" in err
    assert sum(resumed.counts["ineq.22"].values()) == 3        # never 3 + the bad ones
    assert resumed.counts == whole.counts


def test_a_bad_line_in_a_resumed_sweep_from_the_command_line_is_one_warning(tmp_path, capsys):
    out = tmp_path / "cli"
    _journal_with_bad_lines(out, 3)
    capsys.readouterr()
    assert main(["sweep", "--resume", str(out)], out=__import__("io").StringIO()) in (0, 1, 3)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "skipped" in err and "Traceback" not in err


def test_a_failed_append_leaves_the_journal_whole_to_its_last_line(tmp_path, monkeypatch):
    j = Journal.start(str(tmp_path), {"kind": "pvs-verify test"})
    j.append({"index": 0, "x": 1})
    real = os.write

    def disk_full(fd, data):
        real(fd, bytes(data[:5]))                  # part of the line written, then no space
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(jmod.os, "write", disk_full)
    with pytest.raises(JournalWriteError, match="No space left on device"):
        j.append({"index": 1, "x": 2})
    monkeypatch.undo()
    j.close()
    again = Journal.read(str(tmp_path))
    assert again.records == {0: {"index": 0, "x": 1}} and again.skipped == 0


@pytest.mark.parametrize("when", ["before", "after"])
def test_a_stop_while_a_scenario_is_journaled_waits_for_its_line_and_counts_it(
        tmp_path, when):
    """SIGTERM (the command line's handler) just before or just after a record's line is
    written: the line is written whole and counted, then the sweep stops, and the count it
    gives is the journal's. "before" is the case that once said one more than the journal held
    (the record counted before its line); "after" keeps the order: line first, then count."""
    from conftest import sigterm_in_write
    from pvs_verify.model.scenario import Scenario
    from pvs_verify.runtime import stopping

    with sigterm_in_write(b'"index": 1,', when):
        with pytest.raises(stopping.Stopped) as stop:
            run_sweep(3, 2, Scenario().with_(duration=3.0), ["ineq.22"], workers=1,
                      out_dir=str(tmp_path), progress=None)
    kept = Journal.read(str(tmp_path))
    assert stop.value.done == len(kept.records) == 2 and kept.skipped == 0
    assert sorted(kept.records) == [0, 1]


def test_a_full_disk_during_a_sweep_is_one_line_and_exit_4(tmp_path, monkeypatch, capsys):
    real = os.write
    calls = {"n": 0}

    def fills_up(fd, data):
        calls["n"] += 1
        if calls["n"] > 2:                           # the meta line and one record fit
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd, data)

    monkeypatch.setattr(jmod.os, "write", fills_up)
    assert _sweep(tmp_path / "full") == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the journal" in err
    monkeypatch.undo()
    assert len(Journal.read(str(tmp_path / "full")).records) == 1


def _children(pid):
    with open(f"/proc/{pid}/task/{pid}/children") as fh:
        return [int(p) for p in fh.read().split()]


def _alive(pid):
    try:
        with open(f"/proc/{pid}/status") as fh:
            state = next(line for line in fh if line.startswith("State:"))
    except (OSError, StopIteration):
        return False
    return "Z" not in state.split()[1]


def _kill_once_working(cmd, journal, lines):
    """Start ``cmd``; once it has two live children and ``journal`` holds ``lines`` lines,
    kill it with SIGKILL; returns the children seen."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240
    workers = []
    while time.monotonic() < deadline:
        workers = [p for p in _children(proc.pid) if _alive(p)]
        if (len(workers) >= 2 and journal.exists()
                and journal.read_text().count("\n") >= lines):
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    return workers


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.slow
def test_no_worker_outlives_a_sweep_killed_with_sigkill(tmp_path):
    out = tmp_path / "k"
    workers = _kill_once_working(
        [sys.executable, "-m", "pvs_verify.cli", "sweep", "--n", "3000", "--duration", "5",
         "--workers", "2", "--id", "ineq.22", "--out", str(out)], out / "journal.jsonl", 4)
    assert len(workers) >= 2, "the sweep's workers did not start"
    time.sleep(5)
    assert not [p for p in workers if _alive(p)]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.slow
def test_no_worker_outlives_a_repair_killed_with_sigkill(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text("[search]\nmaxiter = 20\npopsize = 8\nscenarios = 2\n[robustness]\n"
                    "n = 4\n[proof]\nclaims = ['kinematic.storage']\n")
    out = tmp_path / "r"
    workers = _kill_once_working(
        [sys.executable, "-m", "pvs_verify.cli", "repair", "--spec", str(spec), "--workers", "2",
         "--out", str(out)], out / "search" / "journal.jsonl", 3)
    assert len(workers) >= 2, "the repair's search pool did not start"
    time.sleep(5)
    assert not [p for p in workers if _alive(p)]


def test_a_worker_set_up_for_a_pool_dies_with_its_parent():
    """The pools' initializer asks the kernel to kill the worker when its parent dies."""
    import ctypes

    from pvs_verify.runtime.processes import worker_setup

    if not sys.platform.startswith("linux"):
        pytest.skip("prctl is Linux's")
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:
        worker_setup(os.getppid())
        value = ctypes.c_int(0)
        ctypes.CDLL(None).prctl(2, ctypes.byref(value), 0, 0, 0)   # PR_GET_PDEATHSIG
        os.write(write, str(value.value).encode())
        os._exit(0)
    os.close(write)
    assert int(os.read(read, 16)) == signal.SIGKILL
    os.waitpid(pid, 0)


def test_a_worker_that_dies_once_is_said_and_its_scenarios_are_checked_again(
        tmp_path, monkeypatch, capsys):
    """The pool breaks; the scenarios not finished are checked again one at a time, and those
    that finish then keep their result: the counts equal a run without the death."""
    from pvs_verify.studies import sweep

    real = sweep.check_scenario
    marker = tmp_path / "died"

    def dies_once_on_2(s, ids=None, **options):
        if s.name.endswith("-2") and not marker.exists():
            marker.write_text("x")
            os._exit(9)
        return real(s, ids, **options)

    ids = ["ineq.22"]
    base = sweep.Scenario().with_(duration=3.0)
    monkeypatch.setattr(sweep, "check_scenario", dies_once_on_2)   # inherited by the workers
    broken = run_sweep(6, 8, base, ids, workers=2, progress=None)
    monkeypatch.setattr(sweep, "check_scenario", real)
    err = capsys.readouterr().err
    assert "a worker process died" in err and err.count("\n") == 1
    whole = run_sweep(6, 8, base, ids, workers=1, progress=None)
    assert broken.errors == [] and broken.counts == whole.counts


def test_a_journal_cut_before_its_first_line_is_refused_and_overwrite_removes_it(tmp_path,
                                                                                capsys):
    out = tmp_path / "cut"
    out.mkdir()
    (out / "journal.jsonl").write_bytes(b"")                # killed as it was being started
    assert _sweep(out) == 2
    assert "holds finished work" in capsys.readouterr().err
    assert main(["sweep", "--resume", str(out)]) == 2
    assert "not a pvs-verify journal" in capsys.readouterr().err
    assert _sweep(out, "--overwrite") in (0, 1, 3)


def test_a_line_cut_by_a_crash_does_not_swallow_the_next_one(tmp_path):
    j = Journal.start(str(tmp_path), {"kind": "pvs-verify test"})
    j.append({"index": 0})
    j.close()
    with open(tmp_path / "journal.jsonl", "ab") as fh:
        fh.write(b'{"index": 1, "x"')                         # cut by a crash
    again = Journal.read(str(tmp_path))
    assert sorted(again.records) == [0] and again.skipped == 1
    again.append({"index": 2})
    again.close()
    assert sorted(Journal.read(str(tmp_path)).records) == [0, 2]


def test_a_line_nested_too_deep_is_skipped_not_a_crash(tmp_path):
    path = _fake_journal(tmp_path, "pvs-verify test")
    with open(path, "a") as fh:
        fh.write("[" * 100000 + "\n")
    assert Journal.read(str(tmp_path)).skipped == 1
    assert jmod.journals_in(tmp_path) == [str(path)]


def test_a_repairs_confirmation_sweep_is_resumed_by_the_repair_not_by_sweep(tmp_path, capsys):
    folder = tmp_path / "robustness"
    _fake_journal(folder, "pvs-verify sweep")
    meta = {"kind": "pvs-verify sweep", "n": 2, "seed": 0, "ids": None, "fixed_gains": True,
            "base": "duration = 1.0\n"}
    (folder / "journal.jsonl").write_text(json.dumps(meta) + "\n")
    assert main(["sweep", "--resume", str(folder)]) == 2
    assert "pvs-verify repair --resume" in capsys.readouterr().err


def test_overwrite_discards_only_the_commands_own_journals(tmp_path):
    out = tmp_path / "sw"
    other = _fake_journal(out / "kept" / "search", "pvs-verify repair search")
    assert _sweep(out) in (0, 1, 3)                          # not this command's journal
    assert _sweep(out, "--overwrite") in (0, 1, 3)
    assert other.exists()
