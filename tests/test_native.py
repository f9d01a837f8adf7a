"""The compiled DOP853 integrator: same algorithm as scipy's, accurate against cvodes, honest
statuses, stiffness switch, compile cache, and the fallback without a C compiler."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pvs_verify import native
from pvs_verify.closed_loop import initial_state, parameter_vector, system
from pvs_verify.experiments import experiment
from pvs_verify.passivity import SETTINGS
from pvs_verify.scenario import ScenarioError, from_dict
from pvs_verify.simulate import _signals, simulate_continuous

pytestmark = pytest.mark.skipif(not native.available(), reason="no working C compiler")


def key_of(s):
    return (s.controller.variant, s.robot.dynamics, s.estimator.kind, s.camera.model)


def scenario(setting="estimated", n=2, **sections):
    return experiment(n).with_(**SETTINGS[setting], **sections)


def test_same_algorithm_as_scipy_dop853():
    """Same tableau, error norm, controller and initial step: the step counts agree and the
    dense output on the grid agrees with scipy's to well within the tolerance."""
    s = scenario("estimated", 2)
    key = key_of(s)
    x0, p = initial_state(s), parameter_vector(s)
    t = np.arange(0, 10.0001, 0.05)
    rows, status, stats = native.integrate(key, x0, p, t, 1e-8, 1e-10)
    assert status == 0 and len(rows) == len(t)
    f = native._rhs_function(system(*key))
    ref = solve_ivp(lambda tt, y: np.concatenate([np.asarray(a).ravel() for a in f(tt, y, p)]),
                    (0, 10.0), rows[0], method="DOP853", rtol=1e-8, atol=1e-10,
                    dense_output=True)
    assert abs(stats["nsteps"] - (ref.t.size - 1)) <= 2
    expected = ref.sol(t).T
    # Rounding differs between the two, and the loop propagates it like any perturbation: they
    # agree within the global error, a few tens of tolerance units after 10 s.
    scale = 1e-10 + np.abs(expected) * 1e-8
    assert np.max(np.abs(rows - expected) / scale) < 100


def test_agrees_with_cvodes_to_the_tolerance():
    for setting in SETTINGS:
        s = scenario(setting, 3, simulation={"rtol": 1e-10, "atol": 1e-12})
        a = simulate_continuous(s.with_(simulation={"integrator": "dop853"}), full=False)
        b = simulate_continuous(s.with_(simulation={"integrator": "cvodes"}), full=False)
        assert a.extra["integrator"] == "dop853" and b.extra["integrator"] == "cvodes"
        assert a.status == b.status == 0
        np.testing.assert_allclose(a.state, b.state, rtol=1e-7, atol=1e-8)
        for name in a.extra["integrals"]:
            np.testing.assert_allclose(a.extra["integrals"][name], b.extra["integrals"][name],
                                       rtol=1e-6, atol=1e-9)


def test_error_decreases_with_the_tolerance():
    """The error control works: against a 1e-13 reference, each 100x tighter tolerance cuts the
    final-state error, and it stays near the requested size."""
    s = scenario("dynamic", 2)
    key, x0, p = key_of(s), initial_state(s), parameter_vector(s)
    t = np.arange(0, 20.0001, 0.05)
    ref = native.integrate(key, x0, p, t, 1e-13, 1e-15)[0]
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        rows = native.integrate(key, x0, p, t, rtol, rtol * 1e-2)[0]
        errors.append(np.max(np.abs(rows - ref) / (np.abs(ref) + 1e-2)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-7


def test_geometry_rows_match_the_casadi_signals():
    s = scenario("estimated", 3)
    r = simulate_continuous(s.with_(simulation={"integrator": "dop853"}), full=False)
    ref = _signals(system(*key_of(s)), r.t, r.state, parameter_vector(s), full=False)
    for name, value in ref.items():
        np.testing.assert_allclose(r.signals[name], value, rtol=1e-12, atol=1e-12)


def test_step_size_underflow_is_a_failure_with_the_rows_reached():
    s = scenario("kinematic", 1)
    rows, status, _ = native.integrate(key_of(s), initial_state(s), parameter_vector(s),
                                       np.arange(0, 5.0001, 0.05), 1e-300, 1e-300)
    assert status == -1 and len(rows) >= 1
    np.testing.assert_array_equal(rows[0, :3], initial_state(s))


def test_step_limit_is_reported():
    s = scenario("dynamic", 2)
    rows, status, stats = native.integrate(key_of(s), initial_state(s), parameter_vector(s),
                                           np.arange(0, 40.0001, 0.05), 1e-9, 1e-11,
                                           max_steps=10)
    assert status == -2 and stats["nsteps"] == 10 and len(rows) < 801


def test_stiff_printed_variant_switches_to_cvodes():
    s = experiment(1).with_(controller={"variant": "printed"}, duration=10.0)
    rows, status, _ = native.integrate(key_of(s), initial_state(s), parameter_vector(s),
                                       np.arange(0, 10.0001, 0.05), 1e-9, 1e-11,
                                       stop_stiff=True)
    assert status == -3
    r = simulate_continuous(s)
    assert r.extra["integrator"] == "cvodes" and "stiff" in r.extra["note"]
    proof = simulate_continuous(s.with_(controller={"variant": "proof"}))
    assert proof.extra["integrator"] == "dop853" and "note" not in proof.extra
    forced = simulate_continuous(s.with_(simulation={"integrator": "dop853"}))
    assert forced.extra["integrator"] == "dop853" and forced.success   # slow but correct
    np.testing.assert_allclose(forced.state[-1], r.state[-1], rtol=1e-6, atol=1e-8)


def test_compiled_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path))
    native.library.cache_clear()
    try:
        native.library(("repaired", "ideal", "exact", "paper"))
        built = sorted((tmp_path / "native").glob("*.so"))
        assert len(built) == 1
        stamp = built[0].stat().st_mtime_ns
        native.library.cache_clear()
        native.library(("repaired", "ideal", "exact", "paper"))
        assert built[0].stat().st_mtime_ns == stamp                       # loaded, not rebuilt
        assert built[0].with_suffix(".c").read_text().count("pvs_rhs") >= 1
    finally:
        native.library.cache_clear()


def test_without_a_compiler_auto_uses_cvodes_and_dop853_says_why(tmp_path, monkeypatch):
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    native.library.cache_clear()
    native.available.cache_clear()
    try:
        with pytest.raises(native.NativeError, match="not found"):
            native.library(("proof", "ideal", "exact", "paper"))
        assert not native.available()
        s = experiment(2).with_(duration=2.0)
        r = simulate_continuous(s)
        assert r.extra["integrator"] == "cvodes" and "compiler" in r.extra["note"]
        with pytest.raises(native.NativeError):
            simulate_continuous(s.with_(simulation={"integrator": "dop853"}))
    finally:
        native.library.cache_clear()
        native.available.cache_clear()


def test_integrator_key_is_validated():
    with pytest.raises(ScenarioError, match="simulation.integrator"):
        from_dict({"simulation": {"integrator": "euler"}})


def test_error_bounds_cover_the_error_against_a_much_tighter_run():
    """The checker's bound (shift of the margin under a 100x tighter rerun) covers the actual
    error of the reported margin, measured against the same checks run 100x tighter again."""
    from pvs_verify.passivity import check_scenario

    ids = ["ineq.22", "ineq.26", "conv.error", "l2.gain"]
    s = experiment(2).with_(duration=20.0)
    reported = {v.id: v for v in check_scenario(s, ids)}
    tighter = {v.id: v for v in check_scenario(
        s.with_(simulation={"rtol": s.simulation.rtol / 100, "atol": s.simulation.atol / 100}),
        ids)}
    for claim_id in ids:
        v = reported[claim_id]
        assert abs(v.margin - tighter[claim_id].margin) <= v.error_bound, claim_id
