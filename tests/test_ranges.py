"""Every number a user gives is in its physical range: a scenario key's on its field (the table
pvs_verify.model.scenario.RANGES is read from the fields), a flag's in
pvs_verify.model.ranges.FLAG_RANGES. A value outside it is exit 2 in one line naming the key or
flag, the range and the unit, before any computing; the docs list the same table (generated). Input
files are read with a size limit, usage errors are one line, and messages show numbers to 6
significant digits and choices as words."""

import importlib
import io
import os
import re
import time
from pathlib import Path

import pytest
import tomli_w

from pvs_verify import cli
from pvs_verify.runtime.inputs import MAX_INPUT_BYTES
from pvs_verify.model.ranges import FLAG_RANGES, Range, RangeError, check_range, shown
from derivations.quoting import number
from pvs_verify.model.scenario import (RANGES, SECTIONS, VECTORS, Scenario, ScenarioError,
                                      from_dict, load_scenario, range_of)

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_KEYS = list(RANGES)
FLAGS = list(FLAG_RANGES)
#: Every number a user gives: the scenario keys and the flags.
ALL_RANGES = {**RANGES, **FLAG_RANGES}


class Computed(AssertionError):
    pass


@pytest.fixture
def no_computing(monkeypatch):
    """Every computing entry of the commands fails the test if it is reached."""
    def computed(*args, **kwargs):
        raise Computed("computed before checking the input")
    for module, name in (("pvs_verify.studies.commands", "default_verdicts"), ("pvs_verify.studies.sweep", "run_sweep"),
                         ("pvs_verify.studies.sweep", "falsify"), ("pvs_verify.numeric.simulation", "simulate"),
                         ("pvs_verify.numeric.checker", "run_checks"), ("pvs_verify.compiled.codegen", "generate"),
                         ("pvs_verify.studies.repair", "repair")):
        monkeypatch.setattr(importlib.import_module(module), name, computed)


def outcome(argv, capsys):
    """(exit code, stderr) of the command line run in this process."""
    code = cli.main(argv, out=io.StringIO())
    return code, capsys.readouterr().err


def one_line_error(err):
    assert err.startswith("pvs-verify: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and "usage:" not in err
    return err


# The table itself.

def _scenario_keys_of_the_format():
    """Every numeric key of the scenario format, from the dataclasses (a vector's entries as
    key[i], a table's entries as key.name)."""
    keys = ["duration"]
    for section, cls in SECTIONS.items():
        for name, f in cls.__dataclass_fields__.items():
            key = f"{section}.{name}"
            default = getattr(cls(), name)
            if key in VECTORS:
                keys += [f"{key}[{i}]" for i in range(VECTORS[key])]
            elif isinstance(default, dict):
                keys += [f"{key}.{k}" for k in default]
            elif isinstance(default, (int, float)) and not isinstance(default, bool):
                keys.append(key)
    return keys


def test_every_numeric_key_of_the_scenario_format_has_a_range_and_no_range_is_stale():
    keys = _scenario_keys_of_the_format()
    for key in keys:
        assert isinstance(range_of(key), Range), key
    covered = {k for k in SCENARIO_KEYS if "*" not in k}
    assert covered <= set(keys)
    assert not any(k.startswith("--") for k in SCENARIO_KEYS)
    assert all(k.startswith("--") for k in FLAGS)
    assert range_of("controller.gains.my_gain") is RANGES["controller.gains.*"]
    assert range_of("controller.gains.l_own") is RANGES["controller.gains.l_*"]
    with pytest.raises(KeyError):
        range_of("camera.fov")


def _actions(parser):
    yield parser, parser._actions
    for sub in getattr(parser, "commands", {}).values():
        yield from _actions(sub)


def test_every_numeric_flag_is_checked_against_the_table():
    parser = cli.build_parser()
    numeric = set()
    for p, actions in _actions(parser):
        for action in actions:
            if action.type is not None and action.choices is None:   # a number, not a word
                flag = next(o for o in action.option_strings if o.startswith("--"))
                assert flag in FLAG_RANGES, (p.prog, flag)
                assert FLAG_RANGES[flag].interval in action.help, (p.prog, flag)
                numeric.add(flag)
    assert numeric == set(FLAGS)


def test_the_experiment_flag_spans_the_presets():
    from pvs_verify.model.experiments import EXPERIMENTS

    r = FLAG_RANGES["--experiment"]
    assert list(range(r.low, r.high + 1)) == sorted(EXPERIMENTS)


def test_the_duration_flag_is_the_scenario_duration():
    assert FLAG_RANGES["--duration"] == RANGES["duration"]


def test_every_bound_is_shown_exactly():
    for key, r in ALL_RANGES.items():
        for bound in (r.low, r.high):
            assert float(number(bound)) == bound, (key, bound, number(bound))


def _docs_tables(text):
    """{key: (range, unit)} of the numeric rows of the tables headed 'key | range | unit ...'
    and 'flag | range | unit' in a page's Markdown ``text`` (a row whose range is an interval;
    Markdown's escapes undone)."""
    rows, inside = {}, False
    for line in text.splitlines():
        line = line.strip()
        if line.startswith(("| key | range | unit |", "| flag | range | unit |")):
            inside = True
            continue
        if not inside or line.startswith("|---"):
            continue
        cells = [re.sub(r"\\(.)", r"\1", c.strip()) for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        match = re.fullmatch(r"`([^`]+)`", cells[0]) if len(cells) >= 3 else None
        if not match:
            inside = False
            continue
        if not cells[1].startswith(("[", "(")):
            continue                     # a choice or a flag, not a number
        assert match.group(1) not in rows, match.group(1)
        rows[match.group(1)] = (cells[1], cells[2])
    return rows


TABLE = {k: (r.interval, r.unit or "-") for k, r in ALL_RANGES.items()}


def _generated_tables():
    """The tables the docs build writes (docs/_ext/pvs_docs.py) for the scenario keys and the
    flags."""
    import sys

    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import pvs_docs
    from pvs_verify.model.scenario import CHOICES

    return (pvs_docs.scenario_table(pvs_docs.scenario_rows(Scenario(), RANGES, CHOICES))
            + "\n" + pvs_docs.flag_table(FLAG_RANGES))


def test_the_docs_list_the_table():
    assert _docs_tables(_generated_tables()) == TABLE


@pytest.mark.parametrize("old, new", [("| `camera.D` | [0.001, 10] | m |",
                                       "| `camera.D` | [0.001, 20] | m |"),
                                      ("| `--n` | [1, 1000000] | scenarios |", ""),
                                      ("| `camera.f` | [1, 1000000] | px |",
                                       "| `camera.f` | [1, 1000000] | mm |")])
def test_the_docs_comparison_catches_a_wrong_or_missing_row(old, new):
    text = _generated_tables()
    assert old in text
    assert _docs_tables(text.replace(old, new, 1)) != TABLE


def test_the_generated_scenario_table_has_every_key_with_its_default():
    """Every key of a scenario file, the choices with their allowed values; a wrong default
    or a key left out shows."""
    import sys

    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    import pvs_docs
    from pvs_verify.model.scenario import CHOICES

    rows = pvs_docs.scenario_rows(Scenario(), RANGES, CHOICES)
    keys = [r[0] for r in rows]
    assert set(RANGES) | set(CHOICES) <= set(keys)
    by_key = {r[0]: r for r in rows}
    assert by_key["camera.f"][3] == repr(Scenario().camera.f)
    assert by_key["robot.pose[2]"][3] == repr(Scenario().robot.pose[2])
    assert by_key["robot.dynamics"][1] == "one of `\"pioneer3dx\"`, `\"ideal\"`" or \
        "pioneer3dx" in by_key["robot.dynamics"][1]
    assert all(r[4] for r in rows if not r[0].startswith("controller.K")), \
        [r[0] for r in rows if not r[4]]
    shifted = pvs_docs.scenario_rows(Scenario().with_(camera={"f": 900.0}), RANGES, CHOICES)
    assert {r[0]: r for r in shifted}["camera.f"][3] == "900.0"


# Ranges and checks.

@pytest.mark.parametrize("r, inside, outside", [
    (Range(1e-3, 10.0, "m"), [1e-3, 10, 10.0, 5], [0.0, 9.99e-4, 10.0000001, float("nan"),
                                                    float("inf"), 10 ** 1900, -(10 ** 1900)]),
    (Range(0.0, 2.0, low_open=True, high_open=True), [1e-300, 1.999], [0.0, 2.0, -1.0]),
    (Range(1e-12, 1e12, either_sign=True), [1e-12, -1e-12, -1e12, 5.0], [0.0, 1e-13, -2e12]),
])
def test_a_range_holds_its_ends_as_stated(r, inside, outside):
    assert all(x in r for x in inside) and not any(x in r for x in outside)


def test_a_check_types_the_number_and_refuses_what_is_not_one():
    def check(key, value):
        return check_range(key, value, ALL_RANGES[key])

    assert check("camera.D", 1) == 1.0 and isinstance(check("camera.D", 1), float)
    assert check("camera.seed", 7) == 7 and isinstance(check("camera.seed", 7), int)
    for key, value in (("camera.D", True), ("camera.D", "0.2"), ("camera.D", [0.2]),
                       ("camera.seed", 1.0), ("--n", 2.5), ("camera.D", None)):
        with pytest.raises(RangeError) as exc:
            check(key, value)
        assert exc.value.key == key and "must be " in exc.value.reason


def test_the_in_range_ends_pass_the_check():
    for key, r in ALL_RANGES.items():
        for end, open_ in ((r.low, r.low_open), (r.high, r.high_open)):
            if open_:
                continue
            key = key.replace("*", "g")
            for value in ((end, -end) if r.either_sign else (end,)):
                assert check_range(key, value, r) == value


def test_numbers_and_values_as_messages_show_them():
    assert number(1 / 30) == "0.0333333" and number(60000.0) == "60000" and number(1e12) == "1e+12"
    assert number(1.23456789e-300) == "1.23457e-300" and number(float("-inf")) == "-inf"
    assert number(10 ** 1899) == "an integer of 1900 digits"
    assert number(int("9" * 1900)) == "an integer of 1900 digits"
    assert number(-(10 ** 5000)) == "a negative integer of 5001 digits"
    assert shown(True) == "true" and shown([0.1, "x"]) == "[0.1, 'x']"
    assert len(shown("x" * 1000)) == 60 and shown([[[[[1]]]]]) == "[[[[...]]]]"


# Scenario values outside their range.

def _concrete(key):
    return key.replace("controller.gains.*", "controller.gains.k1").replace(
        "controller.gains.l_*", "controller.gains.l_1")


def _doc(key, value):
    """A scenario document giving ``key`` the ``value`` (a vector's other entries as the
    defaults; a user's gain named l_... with a user's controller)."""
    if key == "duration":
        return {"duration": value}
    section, rest = key.split(".", 1)
    match = re.fullmatch(r"(\w+)\[(\d)\]", rest)
    if match:
        name, i = match.group(1), int(match.group(2))
        entries = list(getattr(getattr(Scenario(), section), name))
        entries[i] = value
        return {section: {name: entries}}
    if "." in rest:
        table, name = rest.split(".")
        doc = {section: {table: {name: value}}}
        if name.startswith("l_") and table == "gains":
            doc[section].update(K11="k1 + 0*l_1", K22="k2")
        return doc
    return {section: {rest: value}}


def _outside(r):
    """Values just outside a range, below and above."""
    if r.integer:
        return [int(r.low) - 1, int(r.high) + 1]
    if r.either_sign:
        return [0.0, r.low / 2, -r.low / 2, 2 * r.high, -2 * r.high]
    below = r.low if r.low_open else (r.low - abs(r.low) / 2 if r.low else -1.0)
    above = r.high if r.high_open else r.high + abs(r.high) / 2
    return [below, above]


OUT_OF_RANGE = [(key, value) for key in SCENARIO_KEYS for value in _outside(RANGES[key])]


@pytest.mark.parametrize("key, value", OUT_OF_RANGE,
                         ids=[f"{k}={v!r}" for k, v in OUT_OF_RANGE])
def test_a_scenario_value_outside_its_range_is_one_line_exit_2_before_computing(
        key, value, tmp_path, monkeypatch, capsys, no_computing):
    monkeypatch.chdir(tmp_path)
    Path("s.toml").write_text(tomli_w.dumps(_doc(_concrete(key), value)))
    for command in ("simulate", "check"):
        code, err = outcome([command, "--scenario", "s.toml"], capsys)
        assert code == 2
        r = RANGES[key]
        assert f"s.toml: {_concrete(key)}: must be {r.describe()}, got " in one_line_error(err)


@pytest.mark.parametrize("doc", [
    {"target": {"position": [50.0, 0.0]}},              # the docs' extreme but valid cases
    {"controller": {"gains": {"k1": 1e8, "k2": 1e8}}},
    {"controller": {"gains": {"k1": 1e-9, "k2": 1e-9}}},
    {"controller": {"compensation": {"l_v": -0.01}}},   # the signs allowed today
    {"camera": {"f": 1.0}}, {"camera": {"D": 1e-3}},
])
def test_extreme_but_valid_values_pass_validation(doc):
    from_dict({"duration": 3.0, **doc})


def test_an_extreme_valid_camera_gives_verdicts_not_an_internal_error(tmp_path, capsys):
    # f = 1 px puts the loop's poles 12 decades apart: the H-infinity norm of the verdict's
    # details does not converge there, which the detail says.
    path = tmp_path / "s.toml"
    path.write_text("duration = 3.0\n[camera]\nf = 1.0\n")
    code, err = outcome(["check", "--scenario", str(path), "--id", "l2.gain", "--format",
                         "json"], capsys)
    assert code in (0, 1, 3) and "internal error" not in err


@pytest.mark.parametrize("text, key", [
    ("duration = " + "9" * 1900 + "\n", "duration"),
    ("[camera]\nf = " + "9" * 1900 + "\n", "camera.f"),
    ("[camera]\nseed = -" + "9" * 1900 + "\n", "camera.seed"),
    ("[target]\nposition = [" + "1" * 1900 + ", 0.0]\n", "target.position[0]"),
])
def test_a_huge_integer_in_a_scenario_is_exit_2(text, key, tmp_path, capsys, no_computing):
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, err = outcome(["simulate", "--scenario", str(path)], capsys)
    assert code == 2
    assert f"{key}: must be " in one_line_error(err) and "integer of 1900 digits" in err


@pytest.mark.parametrize("text, says", [
    ("duration = " + "9" * 5000 + "\n", "an integer of more than"),
    ("x = " + "[" * 5000 + "]" * 5000 + "\n", "nested too deeply"),
])
def test_toml_that_python_cannot_hold_is_exit_2(text, says, tmp_path, capsys, no_computing):
    path = tmp_path / "s.toml"
    path.write_text(text)
    code, err = outcome(["simulate", "--scenario", str(path)], capsys)
    assert code == 2 and says in one_line_error(err)


# Input files.

@pytest.mark.parametrize("kind", ["/dev/zero", "fifo", "folder"])
def test_a_scenario_that_is_not_a_regular_file_is_refused_at_once(kind, tmp_path, capsys,
                                                                  no_computing):
    path = {"/dev/zero": "/dev/zero", "fifo": str(tmp_path / "fifo"), "folder": str(tmp_path)}[kind]
    if kind == "fifo":
        os.mkfifo(path)                        # no writer: a blocking open would never return
    start = time.perf_counter()
    for argv in (["simulate", "--scenario", path],
                 ["repair", "--spec", path, "--out", str(tmp_path / "out")]):
        code, err = outcome(argv, capsys)
        assert code == 2 and "not a regular file" in one_line_error(err)
    assert time.perf_counter() - start < 10


def test_a_scenario_over_1_mb_is_refused_and_one_of_1_mb_is_read(tmp_path, capsys,
                                                                 no_computing):
    path = tmp_path / "s.toml"
    body = "duration = 5.0\n"
    path.write_text(body + "#" * (MAX_INPUT_BYTES - len(body) - 1) + "\n")
    assert path.stat().st_size == MAX_INPUT_BYTES and load_scenario(path).duration == 5.0
    path.write_text(body + "#" * (MAX_INPUT_BYTES - len(body)) + "\n")
    code, err = outcome(["simulate", "--scenario", str(path)], capsys)
    assert code == 2 and "larger than 1,000,000 bytes" in one_line_error(err)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert exc.value.key == "<file>"


# Flags outside their range.

def _flag_cases():
    argv_of = {"--experiment": [["simulate"], ["check"]], "--duration": [["sweep"]],
               "--n": [["sweep"], ["repair", "--out", "OUT"]], "--seed": [["sweep"]],
               "--workers": [["sweep"], ["repair", "--out", "OUT"]], "--maxiter": [["sweep"]],
               "--budget": [["symbolic"]]}
    assert set(argv_of) == set(FLAGS)
    cases = []
    for flag, argvs in argv_of.items():
        r = FLAG_RANGES[flag]
        values = [str(v) for v in _outside(r)]
        values += (["inf", "nan", "-inf", "1e12"] if not r.integer else
                   ["1000000000000" if r.high < 10 ** 12 else str(10 ** 30)])
        cases += [(argv, flag, value) for argv in argvs for value in values]
    return cases


@pytest.mark.parametrize("argv, flag, value", _flag_cases(),
                         ids=[f"{a[0]} {f} {v}" for a, f, v in _flag_cases()])
def test_a_flag_outside_its_range_is_one_line_exit_2_before_computing(
        argv, flag, value, tmp_path, capsys, no_computing):
    argv = [a.replace("OUT", str(tmp_path / "out")) for a in argv]
    code, err = outcome([*argv, f"{flag}={value}"], capsys)     # "-1" is a value, not a flag
    assert code == 2
    assert f"argument {flag}: must be {FLAG_RANGES[flag].describe()}, got " in one_line_error(err)
    assert err.endswith(f"(see pvs-verify {argv[0]} --help)\n")


def test_a_duration_beyond_the_grid_limit_is_exit_2_and_the_limit_itself_runs(monkeypatch,
                                                                               capsys):
    durations = []

    def run_sweep(n, seed, base, *args, **kwargs):
        durations.append(base.duration)
        raise Computed("reached")
    monkeypatch.setattr("pvs_verify.studies.sweep.run_sweep", run_sweep)
    code, err = outcome(["sweep", "--n", "1", "--duration", "60000"], capsys)
    assert code == 2 and durations == []
    assert one_line_error(err).startswith(
        "pvs-verify: error: --duration 60000: duration / simulation.output_step: 1.2e+06 grid "
        "points; at most 1,000,000")
    assert "duration <= 50000 s at this step" in err
    outcome(["sweep", "--n", "1", "--duration", "50000"], capsys)
    assert durations == [50000.0]


def test_an_integer_flag_of_more_digits_than_python_converts_is_exit_2(capsys, no_computing):
    code, err = outcome(["sweep", "--n", "9" * 5000], capsys)
    assert code == 2 and "got an integer of 5000 digits" in one_line_error(err)


# Usage errors and messages.

@pytest.mark.parametrize("argv", [
    ["sweep", "--n", "x"], ["sweep", "--duration", "soon"], ["--format", "xml"],
    ["sweep", "--bogus", "1"], ["repair"], ["check", "--experiment", "1", "--scenario", "s"],
    ["nonsense"], ["simulate", "--variant", "best"], ["sweep", "--n"],
    ["--format", "junit", "simulate"], ["simulate", "9" * 2000],
])
def test_a_usage_error_is_one_line_with_a_hint_to_the_help(argv, capsys, no_computing):
    code, err = outcome(argv, capsys)
    assert code == 2
    assert re.search(r" \(see pvs-verify( \w+)? --help\)\n$", one_line_error(err)), err
    assert len(err) < 300


def test_help_is_not_an_error(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["sweep", "--help"])
    assert exc.value.code == 0 and "[1, 1000000]" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--variant", "x"], "proof, printed, repaired"),
    (["check", "--variant", "x"], "proof, printed, repaired"),
    (["sweep", "--variant", "x"], "proof, printed, repaired"),
    (["symbolic", "--variant", "x"], "proof, printed, repaired"),
    (["simulate", "--mode", "x"], "continuous, sampled"),
    (["simulate", "--estimator", "x"], "exact, alpha-beta"),
    (["--format", "x"], "text, json, junit"),
    (["simulate", "--format", "x"], "text, json"),
])
def test_choices_are_the_words_a_user_types(argv, words, capsys, no_computing):
    code, err = outcome(argv, capsys)
    assert code == 2 and f"(choose from {words})" in one_line_error(err)
    assert "<" not in err and "Variant." not in err


@pytest.mark.parametrize("table, key, words", [
    ("controller", "variant", "proof, printed, repaired"),
    ("simulation", "mode", "continuous, sampled"),
    ("simulation", "integrator", "auto, bdf, dop853, cvodes"),
    ("estimator", "kind", "exact, alpha-beta"),
    ("camera", "model", "paper, silhouette"),
    ("robot", "dynamics", "pioneer3dx, ideal"),
])
def test_scenario_choices_are_listed_as_words(table, key, words, tmp_path, capsys,
                                              no_computing):
    path = tmp_path / "s.toml"
    path.write_text(f'[{table}]\n{key} = "x"\n')
    code, err = outcome(["simulate", "--scenario", str(path)], capsys)
    assert code == 2 and f"{table}.{key}: must be one of {words}, got 'x'" in one_line_error(err)
    assert "<" not in err


def _most_significant_digits(text):
    """The most significant digits of any number in ``text``."""
    most = 0
    for token in re.findall(r"\d+(?:\.\d+)?(?:e[-+]?\d+)?", text):
        mantissa = token.split("e")[0].replace(".", "").lstrip("0")
        most = max(most, len(mantissa.rstrip("0")) if "." not in token else len(mantissa))
    return most


@pytest.mark.parametrize("text", [
    "[camera]\nD = 1.234567890123e-300\n",
    "duration = 123456789.123456\n",
    "[target]\nposition = [1234.56789012, 0.0]\n",
    "[estimator]\nalpha = 1.9\nbeta = 0.987654321\n",          # beyond 4 - 2 alpha
    "[robot]\npose = [0.0, 0.0, 3.14159265358979]\n",          # the target behind
    "[controller]\nKc = [70.0, 4.0, 1.23456789]\n",
    "[camera]\nmodel = 123456789012345\n",
    "duration = 0.01234567891\n",                             # below the output step
])
def test_numbers_in_messages_have_at_most_6_significant_digits(text, tmp_path, capsys,
                                                               monkeypatch, no_computing):
    monkeypatch.chdir(tmp_path)
    Path("s.toml").write_text(text)
    code, err = outcome(["simulate", "--scenario", "s.toml"], capsys)
    assert code == 2 and _most_significant_digits(one_line_error(err)) <= 6, err


def test_the_digit_counter_sees_a_long_number():
    assert _most_significant_digits("got 1.23456789e-300, at most 1000000") == 9
    assert _most_significant_digits("in [1, 1000000], got 0.0333333") == 6
