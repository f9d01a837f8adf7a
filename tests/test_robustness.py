"""Bad input, numerical edge cases, faults: a one-line error with exit 2, or a run whose
verdicts are honest (never a pass from a run that did not complete), never a traceback."""

import io
import json
import math
import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pvs_verify.runtime.atomic import write_text
from pvs_verify.cli import main
from pvs_verify.model.scenario import SECTIONS, ScenarioError, from_dict, load_scenario

KNOWN = {name: [f.name for f in cls.__dataclass_fields__.values()] for name, cls in SECTIONS.items()}


def toml_value(x):
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return repr(x)
    if isinstance(x, int):
        return str(x)
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, list):
        return "[" + ", ".join(toml_value(v) for v in x) + "]"
    return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in x.items()) + " }"


scalars = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                    st.integers(-10 ** 6, 10 ** 6), st.booleans(),
                    st.sampled_from(["proof", "printed", "ideal", "alpha-beta", "sampled", "x"]))
values = st.one_of(scalars, st.lists(st.floats(-5, 5, allow_nan=False), min_size=0, max_size=4),
                   st.dictionaries(st.sampled_from(["k1", "k2", "a1", "l_v", "k_v", "bogus"]),
                                   st.floats(-10, 10, allow_nan=False), max_size=3))
sections = st.fixed_dictionaries({}, optional={
    name: st.dictionaries(st.sampled_from(keys + ["unknown_key"]), values, max_size=3)
    for name, keys in KNOWN.items()})
documents = st.builds(lambda secs, dur: {**secs, **({"duration": dur} if dur is not None else {})},
                      sections, st.one_of(st.none(), st.floats(0.2, 2.0), st.floats(-1, 0)))


def render(doc):
    lines = [f"duration = {toml_value(doc['duration'])}"] if "duration" in doc else []
    for name, table in doc.items():
        if name == "duration":
            continue
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {toml_value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=documents)
def test_loader_either_accepts_or_names_the_key(tmp_path, doc):
    path = tmp_path / "s.toml"
    path.write_text(render(doc))
    try:
        s = load_scenario(path)
    except ScenarioError as exc:
        assert "\n" not in str(exc) and exc.key
        return
    assert s.duration > 0 and s.camera.f > 0 and s.camera.D > 0


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=documents)
def test_cli_check_never_passes_an_incomplete_run(tmp_path, capsys, doc):
    path = tmp_path / "s.toml"
    path.write_text(render(doc))
    out = io.StringIO()
    code = main(["check", "--scenario", str(path), "--id", "ineq.26", "--id", "conv.error",
                 "--format", "json"], out=out)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert code in (0, 1, 2, 3)
    if code == 2:
        assert err.startswith("pvs-verify: error: ") and err.count("\n") == 1
        return
    for v in json.loads(out.getvalue())["checks"]:
        if not v["detail"]["run"].startswith("status 0"):
            assert v["status"] != "pass", v


@pytest.mark.parametrize("doc, statuses", [
    # integration failure: no integrator meets the tolerance (below the range of
    # simulation.rtol and atol, which every constructor refuses: set past validation)
    ({"simulation": {"rtol": 1e-300, "atol": 1e-300}}, {"error"}),
    # target at the edge of the view: it leaves at once
    ({"target": {"position": [1.5, -0.56]}}, {"inconclusive", "fail"}),
])
def test_numerical_edge_cases_never_pass(doc, statuses):
    from pvs_verify.numeric.checker import check_scenario

    s = from_dict({"duration": 5.0, **{k: v for k, v in doc.items() if k != "simulation"}})
    s = s.with_(simulation={})                  # a Simulation of its own, to be set below
    for key, value in doc.get("simulation", {}).items():
        object.__setattr__(s.simulation, key, value)
    verdicts = check_scenario(s, ["ineq.22", "ineq.26", "conv.error"])
    assert {v.status for v in verdicts} <= statuses | {"fail"}
    assert all(v.status != "pass" for v in verdicts)


@pytest.mark.parametrize("doc", [
    {"target": {"position": [50.0, 0.0]}},                   # d_m = 3.4 px: far away
    {"controller": {"gains": {"k1": 1e8, "k2": 1e8}}},        # huge gains
    {"controller": {"gains": {"k1": 1e-9, "k2": 1e-9}}},      # tiny gains
])
@pytest.mark.slow
def test_extreme_but_valid_scenarios_give_honest_verdicts(doc):
    from pvs_verify.numeric.checker import check_scenario

    s = from_dict({"duration": 3.0, **doc})
    for v in check_scenario(s, ["ineq.26", "conv.error"]):
        assert v.status in ("pass", "fail", "inconclusive", "error")
        if v.status == "pass":
            assert v.margin > v.error_bound and v.detail["run"].startswith("status 0")


@pytest.mark.parametrize("text, key", [("duration = inf\n", "duration"),
                                       ("[camera]\nf = nan\n", "camera.f"),
                                       ("[target]\nvelocity = [0.1, -inf]\n", "target.velocity[1]")])
def test_nan_and_inf_in_a_file_are_rejected(tmp_path, text, key):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load_scenario(path)
    assert exc.value.key == key


def test_atomic_write_leaves_nothing_behind_on_a_crash(tmp_path, monkeypatch):
    target = tmp_path / "report.html"
    write_text(target, "old")

    def crash(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        write_text(target, "new and half written")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]
