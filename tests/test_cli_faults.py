"""The command line under faults: a crash is exit 4 with one line, never a result code; a check
that raises is an `error` verdict; top-level flags reach the subcommand."""

import io
import json
import subprocess
import sys

import pytest

from pvs_verify import cli
from pvs_verify.cli import main


def run(argv):
    out = io.StringIO()
    code = main(argv, out=out)
    return code, out.getvalue()


def _boom(args, out):
    out.write('{"tool": "pvs-verify", "checks": [')      # a partial document
    raise ZeroDivisionError("division by zero somewhere deep")


def test_an_unexpected_exception_is_exit_4_with_one_line_and_no_partial_output(monkeypatch,
                                                                               capsys):
    monkeypatch.setitem(cli.COMMANDS, "symbolic", _boom)
    code, text = run(["symbolic", "--format", "json"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_INTERNAL == 4
    assert text == ""                                    # nothing half-written on stdout
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("pvs-verify: internal error: ZeroDivisionError: division by zero")
    assert "--debug" in err


def test_debug_prints_the_traceback(monkeypatch, capsys):
    monkeypatch.setitem(cli.COMMANDS, "symbolic", _boom)
    assert run(["--debug", "symbolic"])[0] == 4
    assert "Traceback" in capsys.readouterr().err


def test_interrupt_is_130_with_one_line(monkeypatch, capsys):
    def interrupted(args, out):
        raise KeyboardInterrupt
    monkeypatch.setitem(cli.COMMANDS, None, interrupted)
    assert run([])[0] == 130
    assert capsys.readouterr().err == "pvs-verify: interrupted\n"


def test_a_symbolic_check_that_raises_is_an_error_verdict_and_exit_3(monkeypatch):
    from derivations import checks

    def broken():
        raise TypeError("cannot determine truth value of Relational")
    monkeypatch.setitem(checks.CHECKS, "vision.J1", broken)
    code, text = run(["symbolic", "--id", "vision.J1", "--id", "vision.J2", "--format", "json"])
    doc = json.loads(text)
    assert code == 3
    first, second = doc["checks"]
    assert first["id"] == "vision.J1" and first["status"] == "error"
    assert first["paper_ref"] == "(7)-(8)"
    assert "TypeError: cannot determine truth value" in first["detail"]["reason"]
    assert second["status"] == "pass"


@pytest.mark.slow
def test_every_claim_has_one_paper_ref_that_its_verdict_carries(symbolic_verdicts):
    from derivations.checks import CLAIM_IDS
    from derivations.claims import PAPER_REFS

    assert set(PAPER_REFS) == set(CLAIM_IDS)
    assert {i: v.paper_ref for i, v in symbolic_verdicts.items()} == PAPER_REFS


def test_top_level_format_applies_to_the_subcommand():
    code, text = run(["--format", "json", "symbolic", "--id", "vision.J1"])
    assert code == 0 and json.loads(text)["checks"][0]["id"] == "vision.J1"
    # A flag after the subcommand wins over one before it.
    code, text = run(["--format", "json", "symbolic", "--format", "text", "--id", "vision.J1"])
    assert text.startswith("id ")


def test_top_level_verbose_applies_to_the_subcommand():
    quiet = run(["symbolic", "--id", "robustness.eq53"])[1]
    loud = run(["-v", "symbolic", "--id", "robustness.eq53"])[1]
    assert "step_52" in loud and "step_52" not in quiet


def test_a_format_the_subcommand_does_not_write_is_a_usage_error(capsys):
    assert run(["--format", "junit", "simulate"])[0] == 2
    assert "simulate writes text or json" in capsys.readouterr().err


def test_negative_seed_is_exit_2(capsys):
    assert run(["sweep", "--seed", "-1"])[0] == 2
    assert "--seed: must be an integer in [0, 1e+18], got -1" in capsys.readouterr().err


@pytest.mark.slow
def test_unwritable_cache_falls_back_with_a_note(tmp_path):
    # A real process: the cache root is chosen once per process.
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    env = {"PVS_VERIFY_CACHE": str(blocker / "cache"), "PATH": "/usr/bin:/bin",
           "TMPDIR": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-m", "pvs_verify.cli", "simulate", "--format",
                           "json"], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 1, proc.stderr          # experiment 1 / proof loses the target
    assert "is not writable; using" in proc.stderr and "Traceback" not in proc.stderr
    assert json.loads(proc.stdout)["status"] == 1
    assert (tmp_path / f"pvs-verify-cache-{__import__('os').getuid()}" / "functions").is_dir()


def test_cache_follows_xdg_cache_home(tmp_path, monkeypatch):
    from pvs_verify.runtime import cache

    monkeypatch.delenv("PVS_VERIFY_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.root() == tmp_path / "pvs-verify"


@pytest.mark.parametrize("argv", [
    ["codegen", "--out", "{file}"], ["codegen", "--out", "{file}/sub"],
    ["simulate", "--plot", "{file}"], ["sweep", "--n", "1", "--out", "{file}/x"],
    ["sweep", "--search", "ineq.22", "--out", "{file}"], ["report", "--out", "{file}"],
    ["codegen", "--out", "/proc/pvs-verify-test"]])
def test_an_unwritable_output_folder_is_one_line_and_exit_2_before_computing(
        argv, tmp_path, monkeypatch, capsys):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    argv = [a.replace("{file}", str(afile)) for a in argv]

    def no_computing(*args, **kwargs):
        raise AssertionError("computed before checking the output folder")
    for module, name in (("pvs_verify.studies.commands", "default_verdicts"), ("pvs_verify.studies.sweep", "run_sweep"),
                         ("pvs_verify.studies.sweep", "falsify"), ("pvs_verify.numeric.simulation", "simulate"),
                         ("pvs_verify.compiled.codegen", "generate")):
        monkeypatch.setattr(f"{module}.{name}", no_computing)
    code, out = run(argv)
    err = capsys.readouterr().err
    assert code == 2 and out == ""
    assert err.startswith("pvs-verify: error: --") and err.count("\n") == 1


def test_a_writable_output_folder_is_created(tmp_path):
    from pvs_verify.runtime.destinations import ensure_writable_folder

    ensure_writable_folder(tmp_path / "a" / "b")
    assert (tmp_path / "a" / "b").is_dir() and not list((tmp_path / "a" / "b").iterdir())


def test_an_unreachable_dask_scheduler_is_exit_2_within_seconds(capsys):
    import socket
    import time

    with socket.socket() as s:                   # a port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.perf_counter()
    code, _ = run(["sweep", "--n", "2", "--dask", f"tcp://127.0.0.1:{port}"])
    assert code == 2 and time.perf_counter() - start < 10
    assert "--dask: no scheduler answers" in capsys.readouterr().err
    assert run(["sweep", "--n", "2", "--dask", "not an address"])[0] == 2


@pytest.mark.parametrize("doc, keys", [
    ("duration = 1e6\n", "duration / simulation.output_step"),
    ("[simulation]\noutput_step = 1e-5\n", "duration / simulation.output_step"),
    ("duration = 1e6\n[simulation]\nmode = \"sampled\"\noutput_step = 10.0\n",
     "duration / camera.period")])
def test_a_grid_too_large_for_memory_is_exit_2_naming_the_keys(doc, keys, tmp_path, capsys):
    path = tmp_path / "big.toml"
    path.write_text(doc)
    assert run(["simulate", "--scenario", str(path)])[0] == 2
    err = capsys.readouterr().err
    assert keys in err and "at most 1,000,000" in err and err.count("\n") == 1


def test_the_grid_limit_admits_a_grid_at_the_limit():
    from pvs_verify.model.scenario import MAX_GRID_POINTS, from_dict

    s = from_dict({"duration": MAX_GRID_POINTS * 0.05})
    assert s.duration / s.simulation.output_step <= MAX_GRID_POINTS


def test_the_process_entry_exits_with_mains_code_and_ends_at_once_when_interrupted(monkeypatch):
    from pvs_verify import cli

    ended = []
    monkeypatch.setattr(cli.os, "_exit", lambda code: ended.append(code))
    for code in (0, 1, 2, 3, 4):
        monkeypatch.setattr(cli, "main", lambda code=code: code)
        with pytest.raises(SystemExit) as exit_:
            cli.run()
        assert exit_.value.code == code and not ended
    monkeypatch.setattr(cli, "main", lambda: cli.EXIT_INTERRUPTED)
    with pytest.raises(SystemExit):           # reached only because _exit is replaced here
        cli.run()
    assert ended == [130]
