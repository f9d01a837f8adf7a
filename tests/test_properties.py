"""A property of the whole command line, on generated scenario files and formulas: whatever the
input, the exit code is a documented one other than 4 (0, 1, 2 or 3), an error is one line, and
nothing prints a traceback or hangs (each example runs in a child process stopped after
:data:`HANG` seconds, which fails the test).

Seeded (derandomised) and small in the normal suite; ``PVS_VERIFY_PROPERTIES=long`` runs the
longer profile on demand (``PVS_VERIFY_PROPERTIES=long .venv/bin/python -m pytest
tests/test_properties.py``)."""

import contextlib
import io
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pvs_verify.cli import main
from pvs_verify.runtime.processes import within

#: Seconds an example may take before it counts as a hang.
HANG = 120
settings.register_profile("normal", max_examples=12, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                 HealthCheck.too_slow])
settings.register_profile("long", max_examples=400, deadline=None, derandomize=True,
                          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                 HealthCheck.too_slow])
PROFILE = os.environ.get("PVS_VERIFY_PROPERTIES", "normal")

NAMES = ["x_m", "d_m", "xi_tilde_1", "xi_tilde_2", "xi_d1", "xi_d2", "f", "D", "k1", "k2", "a1",
         "c2", "g", "q"]
numbers = st.one_of(
    st.integers(-10 ** 60, 10 ** 60).map(str),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(["0", "1e-400", "1e400", "0.1000000000000000000001", "(2**2**2**2)",
                     "1" + "0" * 1900, "nan", "inf", "1j", "'s'", "True"]))
atoms = st.one_of(st.sampled_from(NAMES), numbers)
formulas = st.recursive(atoms, lambda child: st.one_of(
    st.tuples(child, st.sampled_from(["+", "-", "*", "/", "**"]), child).map(
        lambda t: f"({t[0]} {t[1]} {t[2]})"),
    st.tuples(st.sampled_from(["Abs", "sqrt", "exp", "log", "tanh", "atan", "Max", "foo",
                               "__import__"]), child).map(lambda t: f"{t[0]}({t[1]})"),
    child.map(lambda c: f"-{c}")), max_leaves=8)
gains = st.dictionaries(st.sampled_from(["g", "k1", "bogus"]),
                        st.one_of(st.floats(allow_nan=True), st.integers(-10 ** 30, 10 ** 30)),
                        max_size=2)


def _toml_string(text):
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _value(x):
    """A TOML number (TOML writes nan and inf as words)."""
    if isinstance(x, float) and x != x:
        return "nan"
    if isinstance(x, float) and abs(x) == float("inf"):
        return "inf" if x > 0 else "-inf"
    return repr(x) if isinstance(x, float) else str(x)


def _document(k11, k22, own, duration):
    lines = [f"duration = {_value(duration)}", "[controller]", f"K11 = {_toml_string(k11)}",
             f"K22 = {_toml_string(k22)}"]
    if own:
        lines.append("[controller.gains]")
        lines += [f"{k} = {_value(v)}" for k, v in own.items()]
    return "\n".join(lines) + "\n"


def _run(argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(argv, out=out)
    return code, err.getvalue()


def _holds(argv):
    done, outcome = within(HANG, _run, argv)
    assert done, f"hung for {HANG} s: {argv}"
    code, err = outcome
    assert code in (0, 1, 2, 3), (code, err)
    assert "Traceback" not in err, err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("pvs-verify: error: "), err


@settings(settings.get_profile(PROFILE))
@given(k11=formulas, k22=st.one_of(formulas, st.just("k2/(c2 + Abs(xi_tilde_2))")), own=gains,
       duration=st.one_of(st.floats(0.05, 0.2), st.floats(allow_nan=True)),
       command=st.sampled_from([["symbolic", "--id", "kinematic.storage", "--budget", "1"],
                                ["symbolic", "--id", "kinematic.passivity_identity",
                                 "--budget", "1"],
                                ["simulate", "--mode", "sampled"]]))
def test_every_formula_is_decided_or_refused_in_one_line(tmp_path, k11, k22, own, duration,
                                                          command):
    path = tmp_path / "s.toml"
    path.write_text(_document(k11, k22, own, duration))
    _holds([a.replace("{tmp}", str(tmp_path)) for a in command] + ["--scenario", str(path)])
