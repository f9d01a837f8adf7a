"""Every scenario field carries its rule (range and unit, entries, table, choices, a rule of its
own) as its metadata, and one validate() applies them: every constructor, with_ and the file
reader refuse the same values with the same one-line message. Every numeric field has a range,
every class documents its fields (numpydoc Attributes, with their units), and no code looks a
key up by its name."""

import ast
import dataclasses
import enum
import inspect
import re
from pathlib import Path

import pytest

from pvs_verify.model import ranges, scenario
from pvs_verify.model.ranges import Range
from pvs_verify.model.scenario import (RANGES, SECTIONS, Camera, Robot, Scenario,
                                      ScenarioError, from_dict, validate)

ROOT = Path(__file__).resolve().parents[1]
CLASSES = (Scenario, *SECTIONS.values())


def _outside(r):
    """A value just outside a range."""
    if r.integer:
        return int(r.high) + 1
    return 2 * r.high if r.either_sign or not r.high_open else r.high


def _with_args(key, value):
    """``with_`` arguments giving ``key`` (``duration``, ``camera.f``, ``robot.pose[2]``,
    ``controller.gains.k1``) the ``value``, the rest as the defaults."""
    if "." not in key:
        return {key: value}
    section, rest = key.split(".", 1)
    match = re.fullmatch(r"(\w+)\[(\d)\]", rest)
    current = getattr(Scenario(), section)
    if match:
        name, i = match.group(1), int(match.group(2))
        entries = list(getattr(current, name))
        entries[i] = value
        return {section: {name: tuple(entries)}}
    if "." in rest:
        table, name = rest.split(".")
        return {section: {table: {**getattr(current, table), name: value}}}
    return {section: {rest: value}}


CONCRETE = {k.replace("gains.l_*", "gains.l_v").replace("gains.*", "gains.k1"): r
            for k, r in RANGES.items()}


@pytest.mark.parametrize("key", list(CONCRETE))
def test_with_refuses_a_value_outside_its_range_as_the_file_does(key):
    value = _outside(CONCRETE[key])
    args = _with_args(key, value)
    with pytest.raises(ScenarioError) as by_with:
        Scenario().with_(**args)
    with pytest.raises(ScenarioError) as by_file:
        from_dict(args)
    assert str(by_with.value) == str(by_file.value)
    assert by_with.value.key == key and f"must be {CONCRETE[key].describe()}, got " in \
        str(by_with.value)


def test_with_accepted_anything_before_and_refuses_now():
    """The cases ``with_`` let through before: a value out of range, a wrong type, an unknown
    choice, a broken cross-field rule."""
    s = Scenario()
    for args, says in [
        ({"camera": {"f": -1.0}}, "camera.f: must be a number in [1, 1000000] px, got -1"),
        ({"duration": 0.0}, "duration: must be a number in (0, 1000000] s, got 0"),
        ({"robot": {"pose": (0.0, 0.0)}}, "robot.pose: must be an array of 3 numbers"),
        ({"camera": {"model": "fisheye"}}, "camera.model: must be one of paper, silhouette"),
        ({"camera": {"seed": 1.5}}, "camera.seed: must be an integer in [0, 1e+18], got 1.5"),
        ({"estimator": {"alpha": 1.9, "beta": 0.5}}, "estimator.beta: must be in (0, 4 - 2 "
                                                     "alpha) = (0, 0.2) for a stable filter"),
        ({"duration": 1.0, "simulation": {"output_step": 2.0}},
         "simulation.output_step: must not exceed duration"),
        ({"controller": {"xi_d": (400.0, 270.0)}}, "controller.xi_d: desired x_m lies outside"),
        ({"controller": {"gains": {**s.controller.gains, "g": 1.0}}},
         "controller.gains.g: unknown key"),
        ({"controller": {"K11": "k1"}}, "controller.K22: missing"),
        ({"robot": {"limits": 1}}, "robot.limits: must be true or false, got 1"),
    ]:
        with pytest.raises(ScenarioError) as exc:
            s.with_(**args)
        assert str(exc.value).startswith(says), str(exc.value)
        assert "\n" not in str(exc.value)


def test_every_constructor_validates_and_types_its_values():
    with pytest.raises(ScenarioError, match=r"^camera\.D: must be a number in \[0\.001, 10\] m"):
        Camera(D=0.0)
    with pytest.raises(ScenarioError, match=r"^duration: "):
        Scenario(duration=-1.0)
    with pytest.raises(ScenarioError, match=r"^robot\.pose\[2\]: "):
        dataclasses.replace(Robot(), pose=(0.0, 0.0, 11.0))
    robot = Robot(pose=[0, 0, 1], dynamics="ideal")
    assert robot.pose == (0.0, 0.0, 1.0) and all(type(x) is float for x in robot.pose)
    assert robot.dynamics is scenario.Dynamics.IDEAL
    s = Scenario().with_(duration=5, camera={"seed": 3})
    assert type(s.duration) is float and type(s.camera.seed) is int
    assert s == from_dict({"duration": 5, "camera": {"seed": 3}})


def test_an_alias_is_read_by_with_as_by_the_file(capsys):
    s = Scenario().with_(simulation={"integrator": "lsoda"})
    assert s.simulation.integrator is scenario.Integrator.BDF
    assert from_dict({"simulation": {"integrator": "lsoda"}}) == s


def test_a_file_table_changes_only_the_entries_it_gives():
    s = from_dict({"controller": {"gains": {"k1": 0.5}}})
    assert s.controller.gains == {**Scenario().controller.gains, "k1": 0.5}
    assert list(s.controller.gains) == list(Scenario().controller.gains)


def unruled_fields(cls):
    """The fields of ``cls`` whose default is a number, an array or a table of numbers but
    that carry no range, entries or table (or whose entries do not match the default's
    length)."""
    out = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)
        meta = f.metadata
        if isinstance(default, enum.Enum):
            if "choices" not in meta:
                out.append(f.name)
            continue
        if dataclasses.is_dataclass(default) or isinstance(default, (bool, str)):
            continue
        if isinstance(default, (int, float)) and not isinstance(meta.get("range"), Range):
            out.append(f.name)
        elif isinstance(default, tuple) and len(meta.get("entries", ())) != len(default):
            out.append(f.name)
        elif isinstance(default, dict) and not meta.get("table"):
            out.append(f.name)
        elif not isinstance(default, (int, float, tuple, dict)) and "choices" not in meta:
            out.append(f.name)
    return out


def test_every_numeric_field_carries_a_range():
    assert {cls.__name__: unruled_fields(cls) for cls in CLASSES} == {
        cls.__name__: [] for cls in CLASSES}


def test_a_field_without_its_range_is_caught():
    @dataclasses.dataclass(frozen=True)
    class Bare:
        gain: float = 1.0
        pair: tuple = dataclasses.field(default=(1.0, 2.0),
                                        metadata={"entries": (ranges.GAIN,)})
        ok: float = dataclasses.field(default=1.0, metadata={"range": ranges.GAIN})
        word: str = "x"
        mode: scenario.Mode = scenario.Mode.SAMPLED

    assert unruled_fields(Bare) == ["gain", "pair", "mode"]
    with pytest.raises(TypeError, match="gain: the field carries no rule"):
        validate(Bare())


def attributes(cls):
    """{name: description} of the numpydoc Attributes section of ``cls``'s docstring (a line
    ``a, b : type`` documents both)."""
    doc = inspect.getdoc(cls) or ""
    if "Attributes\n----------\n" not in doc:
        return {}
    body = doc.split("Attributes\n----------\n", 1)[1]
    out, names = {}, []
    for line in body.splitlines():
        if line and not line.startswith(" "):
            if re.fullmatch(r"[\w, ]+ : .+|\w+", line) is None:
                break
            names = [n.strip() for n in line.split(" : ")[0].split(",")]
            for n in names:
                out[n] = ""
        else:
            for n in names:
                out[n] += line.strip() + " "
    return out


def attribute_problems(cls):
    """What the Attributes section of ``cls`` misses: a field, or a unit of its ranges (written
    ``[unit]`` in its description)."""
    documented = attributes(cls)
    problems = []
    for f in dataclasses.fields(cls):
        if f.name not in documented:
            problems.append(f"{cls.__name__}.{f.name}: not in Attributes")
            continue
        units = [r.unit for r in (f.metadata.get("range"), *f.metadata.get("entries", ()))
                 if r is not None and r.unit]
        problems += [f"{cls.__name__}.{f.name}: no [{u}]" for u in units
                     if f"[{u}]" not in documented[f.name]]
    return problems


def test_every_scenario_class_documents_its_fields_and_their_units():
    assert [p for cls in CLASSES for p in attribute_problems(cls)] == []


def test_a_missing_attribute_or_unit_is_caught():
    @dataclasses.dataclass(frozen=True)
    class Sparse:
        """A section.

        Attributes
        ----------
        f : float
            Focal length (no unit given).
        """

        f: float = dataclasses.field(default=1.0, metadata={"range": ranges.PIXELS})
        noise: float = dataclasses.field(default=0.0, metadata={"range": ranges.PIXELS})

    assert attribute_problems(Sparse) == ["Sparse.f: no [px]", "Sparse.noise: not in Attributes"]


def name_based_cases(source):
    """Where ``source`` looks a scenario key up by its name: a comparison with, a
    ``startswith``/``endswith`` of, or a dict literal keyed by a dotted key or a gain-name
    prefix (``"camera.seed"``, ``"controller.gains"``, ``"l_"``)."""
    def keyish(node):
        return isinstance(node, ast.Constant) and isinstance(node.value, str) and (
            re.fullmatch(r"[a-z]+\.[A-Za-z_]+(\[\d\])?(\.[\w*]+)?", node.value) is not None
            or re.fullmatch(r"[a-z]+_", node.value) is not None)

    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare) and any(
                keyish(n) or isinstance(n, (ast.Tuple, ast.List, ast.Set))
                and any(keyish(e) for e in n.elts) for n in (node.left, *node.comparators)):
            out.append(node.lineno)
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                node.func.attr in ("startswith", "endswith") and any(map(keyish, node.args)):
            out.append(node.lineno)
        elif isinstance(node, ast.Dict) and any(keyish(k) for k in node.keys if k is not None):
            out.append(node.lineno)
    return sorted(out)


def test_no_key_is_looked_up_by_its_name():
    for module in (scenario, ranges):
        assert name_based_cases(Path(module.__file__).read_text()) == [], module.__name__


def test_the_scan_finds_the_old_special_cases():
    old = ('RANGES = {"camera.f": F, "controller.gains.l_*": S}\n'
           'if key == "controller.gains":\n    pass\n'
           'if k.startswith("l_"):\n    pass\n'
           'if key in ("camera.seed", "robot.pose"):\n    pass\n'
           'message = "controller.xi_d: outside"\n')
    assert name_based_cases(old) == [1, 2, 4, 6]


@pytest.mark.parametrize("command", [["symbolic"], ["sweep", "--n", "1"]])
def test_a_variant_flag_that_a_users_controller_refuses_is_one_line_exit_2(command, capsys):
    import io

    from pvs_verify import cli

    path = ROOT / "examples" / "radial_controller.toml"
    code = cli.main([*command, "--scenario", str(path), "--variant", "printed"],
                    out=io.StringIO())
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "--variant printed: controller.variant: must be 'proof' with a user's K" in err


def test_with_gives_the_copy_replace_gives_checking_only_what_it_changes(monkeypatch):
    """``with_`` checks the fields it changes and every rule, not the ones it keeps (checked
    when the scenario was made): the copy equals the one ``dataclasses.replace`` makes, field
    by field and in type, a kept table is the scenario's own copy, and an unknown field is
    the TypeError ``replace`` raises."""
    s = Scenario()
    for args in [{"target": {"position": (2, -0.5), "amplitude": 0.2}},
                 {"controller": {"gains": {**s.controller.gains, "k1": 2}, "Kc": (3, 4)}},
                 {"robot": {"dynamics": "ideal"}, "estimator": {"kind": "alpha-beta"}},
                 {"name": "x", "duration": 12}]:
        fast = s.with_(**args)
        slow = dataclasses.replace(s, **{
            k: dataclasses.replace(getattr(s, k), **v) if isinstance(v, dict) else v
            for k, v in args.items()})
        assert fast == slow
        for section in scenario.SECTIONS:
            for f in dataclasses.fields(getattr(s, section)):
                a, b = getattr(getattr(fast, section), f.name), getattr(getattr(slow, section),
                                                                        f.name)
                assert type(a) is type(b), (section, f.name)
    kept = s.with_(controller={"Kc": (3, 4)})
    assert kept.controller.gains == s.controller.gains
    assert kept.controller.gains is not s.controller.gains
    with pytest.raises(TypeError, match="no field 'gain'"):
        s.with_(controller={"gain": 1})
    # Only the changed fields are checked (and every rule): the kept ones are not looked at.
    seen = []
    original = scenario._field_value
    monkeypatch.setattr(scenario, "_field_value",
                        lambda key, f, value: seen.append(key) or original(key, f, value))
    s.with_(target={"period": 30})
    assert seen == ["target.period", "target"]
