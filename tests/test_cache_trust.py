"""The cache is trusted only as far as it is checked: every entry is keyed by every file of the
package (no list kept by hand) and the versions, loaded only when its content matches the
digest sealed at its build and it names itself by its key, and built again otherwise; the cache
folder is private to the user or not used."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import pvs_verify
from pvs_verify.runtime import cache
from pvs_verify.compiled import integrators
from pvs_verify.cli import main

PROBE = ("proof", "ideal", "exact", "paper")


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """A private, empty cache folder for this test (the root is chosen once per value)."""
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(folder))
    return folder


# ------------------------------------------------------------------------------------- keys

def test_an_edit_to_any_file_of_the_package_changes_every_key(tmp_path):
    """Each file of a copy of the package, edited in turn, changes the digest every key starts
    from; so do a new file and a removed one."""
    copies = []
    for top in cache._package_roots():
        shutil.copytree(top, tmp_path / top.name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        copies.append(tmp_path / top.name)
    before = cache.source_digest(copies)
    files = cache.source_files(copies)
    assert len(files) > 40 and any(name.endswith("target_motion.py") for name, _ in files)
    assert any(name.endswith(".c") for name, _ in files)
    for name, path in files:
        original = path.read_bytes()
        path.write_bytes(original + b"\n")
        assert cache.source_digest(copies) != before, name
        path.write_bytes(original)
    assert cache.source_digest(copies) == before
    extra = copies[0] / "new_module.py"
    extra.write_text("x = 1\n")
    assert cache.source_digest(copies) != before
    extra.unlink()
    files[0][1].unlink()
    assert cache.source_digest(copies) != before


def test_every_module_of_the_project_that_builds_an_entry_is_a_file_the_key_covers():
    """Whatever the layout: every module of this repository loaded once the closed loops, the
    sampled loop and the Functions are built is one of the files the key hashes."""
    from pvs_verify.model import closed_loop, casadi_functions
    from pvs_verify.compiled import sampled_loop   # noqa: F401 - loaded

    integrators.library(PROBE)
    repo = Path(pvs_verify.__file__).resolve().parents[1]
    covered = {path.resolve() for _, path in cache.source_files()}
    loaded = {Path(m.__file__).resolve() for m in list(sys.modules.values())
              if getattr(m, "__file__", None)}
    # Not ours: the tests, the docs build's own extensions (the notebook test loads
    # docs/_ext) and the benchmark scripts (a test loads bench_sweep's stage budget): the
    # package never imports them; and venvs inside the repository.
    ours = {p for p in loaded if repo in p.parents
            and not {"tests", "docs", "benchmarks"} & set(p.relative_to(repo).parts)
            and not {"site-packages", "dist-packages"} & set(p.parts)}
    assert ours and ours <= covered, sorted(map(str, ours - covered))


def test_an_edit_to_the_target_motion_in_a_copy_of_the_package_names_another_library(
        tmp_path):
    """The case that was stale: target_motion.py is compiled into every closed loop."""
    copy = tmp_path / "site"
    for top in cache._package_roots():
        shutil.copytree(top, copy / top.name,
                        ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    code = ("import pvs_verify, pvs_verify.compiled.integrators as n, pvs_verify.compiled.sampled_loop as s;"
            "print(pvs_verify.__file__); print(n.entry(('proof','pioneer3dx','exact','paper'))[1])")
    env = {**os.environ, "PYTHONPATH": str(copy), "PVS_VERIFY_CACHE": str(tmp_path / "c")}

    def key():
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, timeout=120, check=True, cwd=tmp_path).stdout.split()
        assert out[0].startswith(str(copy))          # the copy is the package imported
        return out[1]

    before = key()
    target = copy / "pvs_verify" / "model" / "target_motion.py"
    target.write_text(target.read_text() + "\n# edited\n")
    assert key() != before


def test_the_key_follows_the_versions_and_the_compiler(monkeypatch):
    before = integrators.entry(PROBE)[1]
    monkeypatch.setattr(cache, "_versions", lambda: ["another casadi"])
    cache._installed_digest.cache_clear()
    try:
        assert integrators.entry(PROBE)[1] != before
    finally:
        monkeypatch.undo()
        cache._installed_digest.cache_clear()
    assert integrators.entry(PROBE)[1] == before
    monkeypatch.setattr(integrators, "compiler_identity", lambda command: "another compiler")
    assert integrators.entry(PROBE)[1] != before


# --------------------------------------------------------------------------- verified loads

def _simulate(env):
    proc = subprocess.run([sys.executable, "-m", "pvs_verify.cli", "simulate", "--experiment",
                           "2", "--format", "json"], capture_output=True, text=True, env=env,
                          timeout=600)
    return proc


def _numbers(proc):
    """The run's output without its wall time."""
    doc = json.loads(proc.stdout)
    doc.pop("wall_time_s")
    return doc


@pytest.fixture(scope="module")
def built_cache(tmp_path_factory):
    """A cache holding what ``simulate --experiment 2`` builds, and that run's output."""
    folder = tmp_path_factory.mktemp("built") / "cache"
    folder.mkdir(mode=0o700)
    proc = _simulate({**os.environ, "PVS_VERIFY_CACHE": str(folder)})
    assert proc.returncode == 0, proc.stderr
    return folder, _numbers(proc)


def _corrupt_truncated(path, other):
    path.write_bytes(path.read_bytes()[:path.stat().st_size // 2])


def _corrupt_empty(path, other):
    path.write_bytes(b"")


def _corrupt_random(path, other):
    import numpy as np

    path.write_bytes(np.random.default_rng(5).bytes(path.stat().st_size))


def _corrupt_other_build_resealed(path, other):
    """A valid library of another structure put under the name, its digest rewritten to match:
    only the library's own key tells it apart."""
    key = Path(f"{path}.sha256").read_text().split()[1]
    shutil.copyfile(other, path)
    cache.seal(path, key)


def _corrupt_other_build(path, other):
    shutil.copyfile(other, path)


@pytest.mark.parametrize("corrupt", [_corrupt_truncated, _corrupt_empty, _corrupt_random,
                                     _corrupt_other_build, _corrupt_other_build_resealed],
                         ids=lambda f: f.__name__[len("_corrupt_"):])
@pytest.mark.slow
def test_a_damaged_or_foreign_library_is_built_again_and_the_numbers_are_unchanged(
        corrupt, built_cache, tmp_path):
    folder, expected = built_cache
    copy = tmp_path / "cache"
    shutil.copytree(folder, copy)
    from pvs_verify.model.closed_loop import structure
    from pvs_verify.model.experiments import experiment

    library = copy / "native" / integrators.entry(structure(experiment(2)))[0].name
    assert library.exists()
    other = integrators.build_library(PROBE)            # a valid library of another structure
    corrupt(library, other)
    proc = _simulate({**os.environ, "PVS_VERIFY_CACHE": str(copy)})
    assert proc.returncode == 0, proc.stderr       # no signal death, no internal error
    assert _numbers(proc) == expected
    assert proc.stderr.count("building it again") == 1, proc.stderr
    assert f"cache entry {library} was not used" in proc.stderr
    # Sealed again: the next run loads it without building.
    assert cache.sealed(library, Path(f"{library}.sha256").read_text().split()[1]) is None


@pytest.mark.slow
def test_a_corrupted_functions_entry_is_derived_again_and_the_numbers_are_unchanged(
        built_cache, tmp_path):
    folder, expected = built_cache
    copy = tmp_path / "cache"
    shutil.copytree(folder, copy)
    (entry,) = (copy / "functions").glob("functions_*.json")
    data = bytearray(entry.read_bytes())
    data[len(data) // 2] ^= 0x01                   # one bit flipped inside a serialized Function
    entry.write_bytes(bytes(data))
    proc = _simulate({**os.environ, "PVS_VERIFY_CACHE": str(copy)})
    assert proc.returncode == 0, proc.stderr
    assert _numbers(proc) == expected
    assert "functions" in proc.stderr and "building it again" in proc.stderr


def _garbage_compiler(monkeypatch):
    """Every build writes a file that is not a library."""
    def garbage(target, compiler, files, args):
        Path(target).write_bytes(b"not a shared library")

    monkeypatch.setattr(integrators, "compile_files", garbage)


def test_a_library_that_fails_again_after_its_rebuild_is_one_error(fresh_cache, monkeypatch):
    _garbage_compiler(monkeypatch)
    with pytest.raises(cache.EntryError, match="built again, does not load"):
        integrators.build_library(("printed", "ideal", "exact", "paper"))


def test_auto_falls_back_to_cvodes_with_a_note_where_the_rebuild_fails(fresh_cache, monkeypatch):
    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.simulation import simulate_continuous

    _garbage_compiler(monkeypatch)
    s = experiment(2).with_(duration=2.0)
    r = simulate_continuous(s)
    assert r.integrator == "cvodes" and "does not load" in r.note
    assert r.success


def test_a_compiled_method_asked_for_whose_rebuild_fails_is_exit_4_in_one_line(
        fresh_cache, monkeypatch, tmp_path, capsys):
    _garbage_compiler(monkeypatch)
    path = tmp_path / "s.toml"
    path.write_text('duration = 2.0\n[simulation]\nintegrator = "bdf"\n')
    assert main(["simulate", "--scenario", str(path)]) == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "built again, does not load" in err
    assert "Traceback" not in err


def test_a_decided_controller_verdict_is_kept_checked_and_used_again(fresh_cache,
                                                                      monkeypatch):
    """A controller's symbolic verdict is kept once decided and used again without any symbolic
    work; an entry whose content was changed (a fail turned into a pass) or that is another
    claim's (resealed under its own key) is not used: the claim is decided again."""
    from derivations import controller_claims
    from pvs_verify.model.scenario import Scenario
    from pvs_verify.studies.commands import controller_verdicts

    s = Scenario().with_(controller={"variant": "printed"})
    ids = ["kinematic.passivity_identity", "kinematic.closed_loop"]
    first = controller_verdicts(s, ids)
    kept = sorted((fresh_cache / "verdicts").glob("*.json"))
    assert len(kept) == 2 and [v.status for v in first] == ["fail", "pass"]
    decided = []
    real = controller_claims.verdicts
    monkeypatch.setattr(controller_claims, "verdicts",
                        lambda *a, **k: decided.append(a[1]) or real(*a, **k))
    assert controller_verdicts(s, ids) == first and decided == []
    identity = next(p for p in kept if p.name.startswith("kinematic.passivity_identity"))
    doc = json.loads(identity.read_text())
    doc["verdict"]["status"] = "pass"
    identity.write_text(json.dumps(doc))
    assert controller_verdicts(s, ids) == first and decided == [["kinematic.passivity_identity"]]
    other = next(p for p in kept if p.name.startswith("kinematic.closed_loop"))
    shutil.copy(other, identity)
    cache.seal(identity, identity.name.split("_", 1)[1][:-len(".json")])
    assert controller_verdicts(s, ids) == first and len(decided) == 2


def test_a_decided_paper_verdict_is_kept_checked_and_used_again(fresh_cache, monkeypatch):
    """The paper's symbolic verdicts are kept once decided and used again without running the
    check; a kept entry changed (a fail turned into a pass) or another claim's (resealed under
    its key) is not used; a check put in place at run time, outside ``derivations``, always
    runs and is never kept; an ``error`` verdict is not kept."""
    from derivations import checks, vision
    from derivations.checks import run_all
    from pvs_verify.studies import commands
    from pvs_verify.studies.commands import symbolic_verdicts

    ids = ["vision.features", "kinematic.v_printed"]
    first = symbolic_verdicts(ids)
    assert first == run_all(ids) and [v.status for v in first] == ["conditional", "fail"]
    kept = sorted((fresh_cache / "verdicts").glob("*.json"))
    assert len(kept) == 2
    decided = []                                     # each verdict decided (and so kept) again
    real = commands._keep_verdict
    monkeypatch.setattr(commands, "_keep_verdict",
                        lambda path, key, v: decided.append(v.id) or real(path, key, v))
    assert symbolic_verdicts(ids) == first and decided == []
    printed = next(p for p in kept if p.name.startswith("kinematic.v_printed"))
    doc = json.loads(printed.read_text())
    doc["verdict"]["status"] = "pass"
    printed.write_text(json.dumps(doc))
    assert symbolic_verdicts(ids) == first and decided == ["kinematic.v_printed"]
    other = next(p for p in kept if p.name.startswith("vision.features"))
    shutil.copy(other, printed)
    cache.seal(printed, printed.name.split("_", 1)[1][:-len(".json")])
    assert symbolic_verdicts(ids) == first and decided == ["kinematic.v_printed"] * 2

    def replaced():
        raise TypeError("a check replaced at run time")
    with monkeypatch.context() as m:
        m.setitem(checks.CHECKS, "vision.features", replaced)
        for _ in range(2):
            verdict, = symbolic_verdicts(["vision.features"])
            assert verdict.status == "error" and "replaced" in verdict.detail["reason"]
    assert len(list((fresh_cache / "verdicts").glob("*.json"))) == 2

    def broken():
        raise TypeError("the derivation broke")
    for entry in (fresh_cache / "verdicts").glob("vision.features_*"):
        entry.unlink()                               # decided again, by our own check
    monkeypatch.setattr(vision, "features_from_projection", broken)
    verdict, = symbolic_verdicts(["vision.features"])
    assert verdict.status == "error" and "the derivation broke" in verdict.detail["reason"]
    assert not list((fresh_cache / "verdicts").glob("vision.features_*.json"))


def test_the_image_jacobian_is_kept_checked_and_derived_again_when_damaged(fresh_cache,
                                                                            capfd):
    """The derivation's image Jacobian is kept once derived and read again without sympy
    work; a truncated entry, or a foreign one resealed under its key (a pickled number), is
    derived again with a note, and what is read is the derived J itself."""
    import inspect
    import pickle

    from derivations import vision
    from pvs_verify.runtime import derived

    name = "derivations.vision.image_jacobian"
    derived_j = inspect.unwrap(vision.image_jacobian)()          # the derivation itself
    calls = []

    def derive():
        calls.append(1)
        return derived_j
    assert derived.keep(name, derive) == derived_j and len(calls) == 1
    (entry,) = (fresh_cache / "derived").glob("*.pickle")
    again = derived.keep(name, derive)
    assert again == derived_j and again is not derived_j and len(calls) == 1   # read, not derived
    entry.write_bytes(entry.read_bytes()[:100])                               # truncated
    assert derived.keep(name, derive) == derived_j and len(calls) == 2
    assert "was not used: its content does not match its digest" in capfd.readouterr().err
    entry.write_bytes(pickle.dumps(42))                                       # foreign, resealed
    cache.seal(entry, entry.name.split("_", 2)[-1][:-len(".pickle")])
    assert derived.keep(name, derive) == derived_j and len(calls) == 3
    assert "not a sympy expression" in capfd.readouterr().err


def test_a_kept_function_asks_the_keeper_once_and_derives_without_one():
    from derivations import kept as kept_module

    asked = []
    previous = kept_module.install_keeper(lambda name, fn: asked.append(name) or fn() + 1)
    try:
        @kept_module.kept
        def two():
            return 2
        assert two() == 3 and two() == 3 and asked == [f"{__name__}.{two.__qualname__}"]
        kept_module.install_keeper(None)

        @kept_module.kept
        def three():
            return 3
        assert three() == 3 and len(asked) == 1
    finally:
        kept_module.install_keeper(previous)


def test_a_verdict_the_budget_left_undecided_is_not_kept(fresh_cache):
    from pvs_verify.model.scenario import load_scenario
    from pvs_verify.studies.commands import controller_verdicts

    s = load_scenario(str(Path(__file__).resolve().parents[1] / "examples" /
                          "user_controller.toml"))
    verdict, = controller_verdicts(s, ["kinematic.v_bounded"], budget=1e-3)
    assert verdict.status == "inconclusive" and "budget" in verdict.summary
    assert not list((fresh_cache / "verdicts").glob("*.json"))


def test_a_sealed_entry_that_does_not_match_is_said_why():
    missing = Path("/nonexistent/entry.so")
    assert cache.sealed(missing, "k") == "no digest beside it"


# ----------------------------------------------------------------------------- the folder

@pytest.fixture
def choose_again(monkeypatch, tmp_path):
    """The root chosen afresh, the temporary folder under ``tmp_path``."""
    import tempfile

    cache._root.cache_clear()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    yield tmp_path / "tmp"
    cache._root.cache_clear()


def _unusable_default(monkeypatch, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.delenv("PVS_VERIFY_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))


def test_a_fallback_that_is_a_link_into_another_users_folder_is_not_used(
        choose_again, monkeypatch, tmp_path, capsys):
    if os.geteuid() != 0:
        pytest.skip("making a folder owned by another user needs root")
    _unusable_default(monkeypatch, tmp_path)
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    os.chown(theirs, 4321, 4321)
    (choose_again / f"pvs-verify-cache-{os.getuid()}").symlink_to(theirs)
    used = cache.root()
    assert used.parent == choose_again and used.name.startswith("pvs-verify-cache-")
    assert not used.is_symlink() and used.stat().st_mode & 0o777 == 0o700
    err = capsys.readouterr().err
    assert "everything compiles again" in err and err.count("\n") == 1


@pytest.mark.parametrize("mode", [0o775, 0o757])
def test_a_default_folder_others_can_write_is_not_used(choose_again, monkeypatch, tmp_path,
                                                       mode, capsys):
    monkeypatch.delenv("PVS_VERIFY_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    default = tmp_path / "xdg" / "pvs-verify"
    default.mkdir(parents=True)
    default.chmod(mode)
    used = cache.root()
    assert used == choose_again / f"pvs-verify-cache-{os.getuid()}"
    assert "not a private folder" in capsys.readouterr().err


def test_the_default_folder_is_made_private(choose_again, monkeypatch, tmp_path):
    monkeypatch.delenv("PVS_VERIFY_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.root() == tmp_path / "xdg" / "pvs-verify"
    assert cache.root().stat().st_mode & 0o777 == 0o700


def test_a_shared_cache_named_by_the_variable_is_used_with_a_warning(choose_again, monkeypatch,
                                                                     tmp_path, capsys):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(shared))
    assert cache.root() == shared
    err = capsys.readouterr().err
    assert "warning" in err and "can be written by others" in err and err.count("\n") == 1


def test_the_cache_command_shows_and_clears(fresh_cache, capsys):
    integrators.build_library(PROBE)
    assert main(["cache"]) == 0
    text = capsys.readouterr().out
    assert str(fresh_cache) in text and "native" in text and " 1 entries" in text
    assert main(["cache", "--format", "json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["kinds"]["native"]["entries"] == 1 and doc["kinds"]["native"]["bytes"] > 1000
    assert main(["cache", "--clear"]) == 0
    text = capsys.readouterr().out
    assert "freed" in text and not (fresh_cache / "native").exists()
