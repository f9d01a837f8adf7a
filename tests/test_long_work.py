"""One runtime for long work: one pool (a worker that dies is run again alone, one that dies
again is named, never a result), one way to stop (a request the command line sets from its
own signal handlers; the work raises Stopped with what it did), and a calling process left as
it was (no signal handler installed, the collector not frozen, no other child ended)."""

import gc
import multiprocessing
import os
import signal
import subprocess
import sys
import time

import pytest

from pvs_verify.runtime import stopping
from pvs_verify.runtime.processes import WorkerDied, WorkerPool


def _square(x):
    return x * x


def _dies_once_on_3(task):
    marker = task[1]
    if task[0] == 3 and not os.path.exists(marker):
        open(marker, "w").close()
        os._exit(9)
    return task[0] * 10


def _always_dies_on_2(x):
    if x == 2:
        os._exit(9)
    return x


def test_a_pool_gives_every_result_and_one_process_forks_nothing():
    with WorkerPool(2) as pool:
        assert sorted(pool.each(_square, range(20))) == [(i, i * i) for i in range(20)]
    before = multiprocessing.active_children()
    with WorkerPool(1) as pool:
        assert list(pool.each(_square, [3, 1, 2])) == [(3, 9), (1, 1), (2, 4)]   # in order
        assert multiprocessing.active_children() == before


def test_a_worker_that_dies_once_is_said_and_its_tasks_run_again(tmp_path, capsys):
    marker = str(tmp_path / "died")
    tasks = [(i, marker) for i in range(8)]
    with WorkerPool(2) as pool:
        got = dict(pool.each(_dies_once_on_3, tasks, what="things"))
    assert got == {(i, marker): i * 10 for i in range(8)}
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a worker process died" in err and "things" in err


def test_a_task_whose_worker_dies_again_alone_is_named_never_a_result(capsys):
    with WorkerPool(2) as pool:
        items = list(pool.each(_always_dies_on_2, [0, 1, 2, 3, 4]))
    assert [task for task, outcome in items if isinstance(outcome, WorkerDied)] == [2]
    assert sorted((t, o) for t, o in items if t != 2) == [(0, 0), (1, 1), (3, 3), (4, 4)]
    # Chunks are split into single tasks when run again: only the culprit is named.
    with WorkerPool(2) as pool:
        chunks = list(pool.each(_chunk_sum, [[0, 1], [2, 3], [4]],
                                split=lambda chunk: [[x] for x in chunk]))
    dead = [task for task, outcome in chunks if isinstance(outcome, WorkerDied)]
    assert dead == [[2]]
    assert sorted(o for _, o in chunks if not isinstance(o, WorkerDied)) in (
        [0, 1, 3, 4], [1, 3, 4])                 # [0, 1] finished whole, or ran again alone
    assert "a worker process died" in capsys.readouterr().err


def _chunk_sum(chunk):
    """Sum of a chunk; a worker holding 2 dies (a module function: the pool pickles it)."""
    for x in chunk:
        _always_dies_on_2(x)
    return sum(chunk)


def _sleep(seconds):
    time.sleep(seconds)
    return seconds


def test_a_pool_left_by_an_exception_ends_its_own_workers_only():
    other = multiprocessing.get_context("fork").Process(target=time.sleep, args=(30,))
    other.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            with WorkerPool(2) as pool:
                for _ in pool.each(_sleep, [0.05, 20, 20]):
                    raise KeyboardInterrupt               # as a stop arrives in the work
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and [
                p for p in multiprocessing.active_children() if p.pid != other.pid]:
            time.sleep(0.05)
        assert [p.pid for p in multiprocessing.active_children()] == [other.pid]
        assert other.is_alive()                           # not the pool's: left alone
    finally:
        other.kill()
        other.join()


def test_long_work_leaves_the_calling_process_as_it_was():
    """The sweep (a pool of two) installs no signal handler and freezes nothing here: what the
    workers set up is theirs."""
    from pvs_verify.model.scenario import Scenario
    from pvs_verify.studies.sweep import run_sweep

    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT)}
    frozen = gc.get_freeze_count()
    run_sweep(4, 3, Scenario().with_(duration=2.0), ["ineq.22"], workers=2, progress=None)
    assert {sig: signal.getsignal(sig) for sig in handlers} == handlers
    assert gc.get_freeze_count() == frozen


def test_a_stop_request_stops_work_between_steps_and_is_forgotten_when_cleared():
    stopping.clear_stop()
    stopping.stop_if_requested(1, 5, None)                   # nothing asked: goes on
    stopping.request_stop()
    with pytest.raises(stopping.Stopped) as info:
        stopping.stop_if_requested(2, 5, "out/journal.jsonl", "scenarios")
    assert str(info.value) == "2 of 5 scenarios done" and info.value.journal == "out/journal.jsonl"
    assert stopping.stop_requested()
    stopping.clear_stop()
    assert not stopping.stop_requested()


def test_ctrl_c_in_a_library_sweep_is_stopped_with_the_count_kept(tmp_path, monkeypatch):
    from pvs_verify.numeric import checker
    from pvs_verify.studies import sweep

    monkeypatch.setattr(checker, "BATCH", 1)      # one scenario at a time (batches: test_batched)
    real = sweep.SweepPlan.check
    calls = {"n": 0}

    def interrupting(self, index):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(self, index)

    monkeypatch.setattr(sweep.SweepPlan, "check", interrupting)
    with pytest.raises(stopping.Stopped) as info:
        sweep.run_sweep(5, 2, sweep.Scenario().with_(duration=2.0), ["ineq.22"], workers=1,
                        out_dir=str(tmp_path), progress=None)
    assert (info.value.done, info.value.n) == (2, 5)
    assert info.value.journal == str(tmp_path / "journal.jsonl")
    assert (tmp_path / "journal.jsonl").read_text().count("\n") == 1 + 2


def _dies_in_a_worker(parent, real):
    def candidate(base, spec, x):
        if os.getpid() != parent:
            os._exit(9)
        return real(base, spec, x)
    return candidate


@pytest.mark.slow
def test_a_repair_candidate_whose_worker_dies_is_an_error_in_one_line(monkeypatch):
    from pvs_verify.model.repair_spec import spec_from
    from pvs_verify.model.repair_spec import structure_base
    from pvs_verify.studies import repair

    spec = spec_from({"structure": {"controller": "repaired"},
                      "search": {"maxiter": 0, "popsize": 2, "scenarios": 0},
                      "performance": {"experiments": [2]}})
    monkeypatch.setattr(repair, "candidate", _dies_in_a_worker(os.getpid(), repair.candidate))
    with pytest.raises(RuntimeError, match="died, also when it ran alone"):
        repair.search_gains(structure_base(spec), spec, workers=2)


def test_a_pools_chunks_keep_every_item_once_in_order():
    assert WorkerPool(2).chunks(list(range(100))) == [list(range(k, min(k + 6, 100)))
                                                       for k in range(0, 100, 6)]
    assert WorkerPool(2).chunks(list(range(3))) == [[0], [1], [2]]
    assert sum(WorkerPool(1).chunks(list(range(1000))), []) == list(range(1000))
    assert max(map(len, WorkerPool(1).chunks(list(range(1000))))) == 16
    assert max(map(len, WorkerPool(1).chunks(list(range(1000)), 64))) == 64
    assert WorkerPool(2).chunks([]) == []


_FAULTS = """
import ctypes, resource
from pvs_verify.runtime.processes import keep_freed_memory

libc = ctypes.CDLL(None)
libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
libc.free.argtypes = [ctypes.c_void_p]

def faults():
    start = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(10):
        # 40 MB written and freed (beyond the 32 MB up to which glibc learns to keep blocks);
        # plain malloc, which asks for no huge pages (numpy does, and is then faulted in by
        # 2 MB where the kernel has them)
        block = libc.malloc(40 << 20)
        ctypes.memset(block, 1, 40 << 20)
        libc.free(block)
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - start

before = faults()
took = keep_freed_memory()
faults()                                          # the heap grows once
print(took, before, faults())
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator only")
def test_a_worker_keeps_freed_memory_for_its_next_arrays():
    """A worker's allocator keeps what a batch frees (no page faulted in and zeroed again for
    the next batch's arrays); run in a process of its own, which the setting then belongs to."""
    out = subprocess.run([sys.executable, "-c", _FAULTS], capture_output=True, text=True,
                         check=True).stdout.split()
    took, before, after = out[0] == "True", int(out[1]), int(out[2])
    assert took
    assert before >= 10 * 5000             # every block mapped and faulted in afresh
    assert after < 100, (before, after)
