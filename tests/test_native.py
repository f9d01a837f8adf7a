"""The compiled integrators (our own C): DOP853 takes the steps of scipy's; BDF and DOP853 agree
with cvodes on every setting, their error falls with the tolerance, a perturbed coefficient
breaks that agreement, every status code is produced with its own message, they are compiled
once into the cache; auto is BDF, else (no C compiler) cvodes, and says why."""

import ctypes
import dataclasses
import shutil

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pvs_verify.compiled import integrators
from pvs_verify.model.closed_loop import build_loop
from pvs_verify.model.experiments import experiment
from pvs_verify.model.casadi_functions import functions
from pvs_verify.model.geometry import first_stop, stop_conditions
from pvs_verify.model.numeric_claims import SETTINGS
from pvs_verify.model.scenario import Scenario, ScenarioError, from_dict
from pvs_verify.numeric.simulation import signals, simulate_continuous
from pvs_verify.studies.sweep import random_scenario

pytestmark = [pytest.mark.needs_cc, pytest.mark.skipif(not integrators.available(),
                                                      reason="no working C compiler")]
METHODS = list(integrators.METHODS)


def scenario(setting="estimated", n=2, **sections):
    return experiment(n).with_(**SETTINGS[setting].overrides, **sections)


def loop_of(s, rtol=None, atol=None, x0=None):
    """The scenario's closed loop, at other tolerances or from another initial state."""
    loop = build_loop(s)
    changes = {k: v for k, v in (("rtol", rtol), ("atol", atol), ("x0", x0)) if v is not None}
    return dataclasses.replace(loop, **changes)


def test_same_algorithm_as_scipy_dop853():
    """Same tableau, error norm, controller and initial step: the step counts agree and the
    dense output on the grid agrees with scipy's to well within the tolerance."""
    s = scenario("estimated", 2)
    loop = loop_of(s, 1e-8, 1e-10)
    p = loop.p
    t = np.arange(0, 10.0001, 0.05)
    rows, status, stats = integrators.integrate(loop, "dop853", grid=t)
    assert status == 0 and len(rows) == len(t)
    f = integrators.right_hand_side(loop.system)
    ref = solve_ivp(lambda tt, y: np.concatenate([np.asarray(a).ravel() for a in f(tt, y, p)]),
                    (0, 10.0), rows[0], method="DOP853", rtol=1e-8, atol=1e-10,
                    dense_output=True)
    assert abs(stats["nsteps"] - (ref.t.size - 1)) <= 2
    expected = ref.sol(t).T
    # Rounding differs between the two, and the loop propagates it like any perturbation: they
    # agree within the global error, a few tens of tolerance units after 10 s.
    scale = 1e-10 + np.abs(expected) * 1e-8
    assert np.max(np.abs(rows - expected) / scale) < 100


def _disagreement(method, setting):
    """Largest difference from cvodes (experiment 3 at rtol 1e-10), in units of rtol 1e-7 and
    atol 1e-8 for the state and rtol 1e-6, atol 1e-9 for the integrals (1 = at the limit)."""
    s = scenario(setting, 3, simulation={"rtol": 1e-10, "atol": 1e-12})
    a = simulate_continuous(s.with_(simulation={"integrator": method}), full=False)
    b = simulate_continuous(s.with_(simulation={"integrator": "cvodes"}), full=False)
    assert a.integrator == method and b.integrator == "cvodes"
    assert b.status == 0
    if a.status != 0 or len(a.t) != len(b.t):
        return np.inf
    worst = np.max(np.abs(a.state - b.state) / (1e-8 + 1e-7 * np.abs(b.state)))
    for name, ref in b.integrals.items():
        worst = max(worst, np.max(np.abs(a.integrals[name] - ref)
                                  / (1e-9 + 1e-6 * np.abs(ref))))
    return worst


@pytest.mark.parametrize("setting", list(SETTINGS))
@pytest.mark.parametrize("method", METHODS)
def test_agrees_with_cvodes_to_the_tolerance(method, setting):
    assert _disagreement(method, setting) <= 1


@pytest.mark.parametrize("method, source, original, perturbed", [
    # BDF: one coefficient of gamma_k = sum 1/j in the corrector (Shampine & Reichelt).
    ("bdf", "bdf.c", "s.gamma[j - 1] + 1.0 / j", "s.gamma[j - 1] + 1.001 / j"),
    # DOP853: the weight of the 8th-order solution's last stage, perturbed by 1e-4.
    ("dop853", None, None, None)])
def test_a_perturbed_coefficient_breaks_the_agreement(method, source, original, perturbed,
                                                      tmp_path, monkeypatch):
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path / "cache"))
    csrc = tmp_path / "csrc"
    shutil.copytree(integrators.sources_folder(), csrc)
    if source:
        text = (csrc / source).read_text()
        assert original in text
        (csrc / source).write_text(text.replace(original, perturbed))
    else:
        head, rest = integrators.tables().split("static const double DOP_B[12] = {", 1)
        values, tail = rest.split("}", 1)
        b = [float(x) for x in values.split(",")]
        b[-1] *= 1 + 1e-4
        (csrc / "dop853_tables.h").write_text(
            head + "static const double DOP_B[12] = {" + ", ".join(map(repr, b)) + "}" + tail)
    monkeypatch.setenv("PVS_VERIFY_CSRC", str(csrc))
    assert _disagreement(method, "estimated") > 1


@pytest.mark.parametrize("method", METHODS)
def test_error_decreases_with_the_tolerance(method):
    """The error control works: against a 1e-13 reference (DOP853), each 100x tighter tolerance
    cuts the error over the grid, and it stays near the requested size."""
    s = scenario("dynamic", 2, duration=20.0)
    ref = integrators.integrate(loop_of(s, 1e-13, 1e-15), "dop853")[0]
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        rows = integrators.integrate(loop_of(s, rtol, rtol * 1e-2), method)[0]
        errors.append(np.max(np.abs(rows - ref) / (np.abs(ref) + 1e-2)))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-7


@pytest.mark.parametrize("method", METHODS)
def test_geometry_rows_match_the_casadi_signals(method):
    s = scenario("estimated", 3)
    r = simulate_continuous(s.with_(simulation={"integrator": method}), full=False)
    assert r.integrator == method
    ref = signals(build_loop(s), r.t, r.state, full=False)
    for name, value in ref.items():
        np.testing.assert_allclose(r.signals[name], value, rtol=1e-12, atol=1e-12)


def _compiled_stop_code(method):
    """pvs_stop_code of a compiled library, called as the batch loop calls it (casadi's calling
    convention): (camera_xz, xi, limits) -> code."""
    lib = ctypes.CDLL(str(integrators.build_library(build_loop(Scenario()).structure, method)))
    fn = lib.pvs_stop_code
    stop = integrators.stop_function()
    w = (ctypes.c_double * (stop.sz_w() + 1))()
    iw = (ctypes.c_longlong * (stop.sz_iw() + 1))()

    def code(xz, xi, limits):
        args = [(ctypes.c_double * len(a))(*a) for a in (xz, xi, limits)]
        out = ctypes.c_double(-1.0)
        arg = (ctypes.POINTER(ctypes.c_double) * 3)(*args)
        res = (ctypes.POINTER(ctypes.c_double) * 1)(ctypes.pointer(out))
        assert fn(arg, res, iw, w, 0) == 0
        return out.value
    return code


@pytest.mark.parametrize("method", METHODS)
def test_the_compiled_stop_rule_is_the_geometry_rule_at_its_boundaries(method):
    """pvs_stop_code, the stop rule compiled into each library and applied row by row, is
    geometry.first_stop's at one row: each code, their order, and the boundaries (z = 0, the
    reaching distance, the image's edge) on both sides."""
    compiled = _compiled_stop_code(method)
    D, width = 0.2, 640.0
    reach = D / 2 + 0.25
    rows = [((0.0, 2.0), 0.0), ((0.0, 0.0), 0.0), ((0.3, -1e-12), 0.0), ((0.3, 1e-12), 0.0),
            ((0.0, reach), 0.0), ((0.0, np.nextafter(reach, 1.0)), 0.0), ((0.0, 2.0), 320.0),
            ((0.0, 2.0), np.nextafter(320.0, 400.0)), ((0.0, 2.0), -400.0),
            ((0.0, 0.1), 500.0), ((0.0, -0.1), 500.0), ((np.nan, 2.0), 0.0)]
    codes = []
    for xz, x_m in rows:
        got = compiled(xz, [x_m, 50.0], [D, width])
        want = first_stop(np.array([xz]), np.array([[x_m, 50.0]]), D, width)[1]
        assert got == want, (xz, x_m)
        codes.append(got)
    assert sorted(set(codes)) == [0, 1, 2, 3]
    behind, near, out = stop_conditions(np.array([0.0]), np.array([-0.1]), np.array([500.0]), D,
                                        width)
    assert behind[0] and near[0] and out[0]          # all three: behind wins, as in first_stop


@pytest.mark.parametrize("method", METHODS)
def test_a_run_ends_in_c_at_the_first_grid_point_where_the_geometry_ends_it(method):
    """With ``limits``, each run ends at the first row where the geometry's rule ends it:
    its rows and signals up to there are the whole run's bit for bit, its stop is the one
    first_stop finds in the whole run's geometry (its row and code), its counters count fewer
    steps; a run the geometry does not end is the whole run. Runs that leave the view midway
    (sweep scenarios), one that does not, and runs ended at t = 0 by each of the other codes
    (the robot placed right before the target, or facing away from it)."""
    kinematic = SETTINGS["kinematic"].overrides
    scenarios = [random_scenario(Scenario(), 3, i).with_(**kinematic,
                                                         simulation={"integrator": method})
                 for i in (5, 6, 0)]
    loops = [build_loop(s) for s in scenarios]
    tx, ty = scenarios[2].target.position
    loops += [loop_of(scenarios[2], x0=np.array([tx - 0.2, ty, 0.0])),     # reached: code 3
              loop_of(scenarios[2], x0=np.array([tx + 1.0, ty, 0.0]))]     # behind: code 2
    lib = integrators.library(loops[0].structure, method)
    limits = [(s.camera.D, s.camera.image_width) for s in scenarios] + [
        (scenarios[2].camera.D, scenarios[2].camera.image_width)] * 2

    def batch(limits):
        return integrators.integrate_batch([lp.x0 for lp in loops], [lp.p for lp in loops],
                                           loops[0].grid, [lp.rtol for lp in loops],
                                           [lp.atol for lp in loops], lib, limits=limits)

    runs, stops = batch(limits), []
    for j, loop in enumerate(loops):
        rows, status, stats = integrators.integrate(loop, method, lib=lib)
        whole = integrators.geometry(loop, loop.grid[:len(rows)], rows, lib=lib)
        want = first_stop(whole["camera_xz"], whole["xi"], *limits[j])
        got_rows, got_status, got_stats = runs.run(j)
        assert runs.stop(j) == want and got_status == status == 0
        n = len(got_rows)
        assert np.array_equal(got_rows, rows[:n])
        assert all(np.array_equal(runs.signals(j, lib)[k], whole[k][:n]) for k in whole)
        if want[0] is None:
            assert n == len(loop.grid) and got_stats == stats
        else:
            assert n == want[0] + 1 and got_stats["nsteps"] < stats["nsteps"] + (n == 1)
        stops.append(want)
    assert [code for _, code in stops] == [1, 1, 0, 3, 2]
    assert 0 < stops[0][0] < len(loops[0].grid) - 1
    # The limits are each run's own: a narrower image ends the first run sooner.
    narrow = batch([(D, w / 2) for D, w in limits])
    assert narrow.stop(0)[1] == 1 and narrow.stop(0)[0] < stops[0][0]


@pytest.mark.parametrize("method", METHODS)
def test_unreachable_accuracy_is_step_underflow_with_the_rows_reached(method):
    s = scenario("kinematic", 1)
    loop = loop_of(s.with_(duration=5.0), 1e-300, 1e-300)
    rows, status, _ = integrators.integrate(loop, method)
    assert status == integrators.STATUS_CODES["PVS_STEP_UNDERFLOW"] and len(rows) >= 1
    np.testing.assert_array_equal(rows[0, :3], loop.x0)


@pytest.mark.parametrize("method", METHODS)
def test_non_finite_start_is_reported(method):
    s = scenario("kinematic", 1)
    x0 = build_loop(s).x0.copy()
    x0[0] = np.nan
    rows, status, _ = integrators.integrate(loop_of(s.with_(duration=1.0), x0=x0), method)
    assert status == integrators.STATUS_CODES["PVS_NONFINITE"] and len(rows) == 1


@pytest.mark.parametrize("method", METHODS)
def test_step_limit_is_reported(method):
    s = scenario("dynamic", 2)
    rows, status, stats = integrators.integrate(loop_of(s.with_(duration=40.0)), method, max_steps=10)
    assert status == integrators.STATUS_CODES["PVS_MAX_STEPS"] and stats["nsteps"] == 10
    assert len(rows) < 801


def test_every_status_has_its_own_message_and_simulate_reports_it():
    assert set(integrators.STATUS_CODES) == {"PVS_DONE", "PVS_NONFINITE", "PVS_MAX_STEPS",
                                  "PVS_STEP_UNDERFLOW"}
    messages = list(integrators.STATUS_MESSAGES.values())
    assert len(set(messages)) == len(messages) and all(messages)
    # Tolerances below their range, which a scenario refuses: set on its closed loop.
    loop = loop_of(scenario("kinematic", 1, duration=2.0), rtol=1e-300, atol=1e-300)
    r = simulate_continuous(loop)
    assert r.status == -1 and not r.success
    assert integrators.STATUS_MESSAGES[integrators.STATUS_CODES["PVS_STEP_UNDERFLOW"]] in r.message


def _without(monkeypatch, tmp_path, *variables):
    """Point the compilers named by ``variables`` (CC) at nothing, with a fresh cache."""
    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path))
    for name in variables:
        monkeypatch.setenv(name, str(tmp_path / "no-such-compiler"))


def test_auto_is_bdf_which_runs_the_stiff_printed_variant_in_few_steps():
    s = experiment(1).with_(controller={"variant": "printed"}, duration=10.0)
    r = simulate_continuous(s)
    assert r.integrator == "bdf" and r.note is None and r.success
    forced = simulate_continuous(s.with_(simulation={"integrator": "dop853"}))
    assert forced.integrator == "dop853" and forced.success   # slow but correct
    assert forced.stats["stiff"] == 1 and "stiff" in forced.note
    assert r.stats["nsteps"] * 5 < forced.stats["nsteps"]
    np.testing.assert_allclose(forced.state[-1], r.state[-1], rtol=1e-6, atol=1e-8)


def test_lsoda_in_an_old_scenario_file_is_read_as_bdf_with_a_note(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "old.toml"
    path.write_text('[simulation]\nintegrator = "lsoda"\n')
    # A fresh process: the note is printed once per process.
    code = ("import sys; from pvs_verify.model.scenario import load_scenario; "
            "print(load_scenario(sys.argv[1]).simulation.integrator); load_scenario(sys.argv[1])")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout == "bdf\n"
    assert proc.stderr.count("simulation.integrator = 'lsoda' is read as 'bdf'") == 1


@pytest.mark.parametrize("method", METHODS)
def test_compiled_once_into_the_cache(tmp_path, monkeypatch, method):
    _without(monkeypatch, tmp_path)
    key = ("repaired", "ideal", "exact", "paper")
    path = integrators.build_library(key, method)
    built = sorted((tmp_path / "native").glob("*.so"))
    assert built == [path]
    stamps = [b.stat().st_mtime_ns for b in built]
    assert integrators.build_library(key, method) == path
    assert [b.stat().st_mtime_ns for b in built] == stamps       # found, not rebuilt
    assert integrators.library(key, method).n == 3 + 7
    assert sorted((tmp_path / "native").glob("*.so")) == built
    source = next((tmp_path / "native").glob("closed_loop_*.c"))
    assert source.read_text().count("pvs_rhs") >= 1


def test_without_a_compiler_auto_uses_cvodes_and_says_why(tmp_path, monkeypatch):
    _without(monkeypatch, tmp_path, "CC")
    with pytest.raises(integrators.NativeError, match="not found"):
        integrators.library(("proof", "ideal", "exact", "paper"))
    assert not any(integrators.available(m) for m in integrators.METHODS)
    s = experiment(2).with_(duration=2.0)
    r = simulate_continuous(s)
    assert r.integrator == "cvodes" and "compiler" in r.note
    with pytest.raises(integrators.NativeError):
        simulate_continuous(s.with_(simulation={"integrator": "dop853"}))


def test_integrator_key_is_validated():
    with pytest.raises(ScenarioError, match="simulation.integrator"):
        from_dict({"simulation": {"integrator": "euler"}})


@pytest.mark.parametrize("method", METHODS)
def test_error_bounds_cover_the_error_against_a_much_tighter_run(method):
    """The checker's bound (shift of the margin under a 100x tighter rerun) covers the actual
    error of the reported margin, measured against the same checks run 100x tighter again."""
    from pvs_verify.numeric.checker import check_scenario

    ids = ["ineq.22", "ineq.26", "ineq.43", "conv.error", "ineq.53", "l2.gain"]
    s = experiment(2).with_(duration=20.0, simulation={"integrator": method})
    reported = {v.id: v for v in check_scenario(s, ids)}
    tighter = {v.id: v for v in check_scenario(
        s.with_(simulation={"rtol": s.simulation.rtol / 100, "atol": s.simulation.atol / 100}),
        ids)}
    for claim_id in ids:
        v = reported[claim_id]
        assert abs(v.margin - tighter[claim_id].margin) <= v.error_bound, claim_id


def test_bdf_jacobian_matches_central_differences():
    """The analytic Jacobian of the BDF's Newton iteration is that of the right-hand side."""
    s = scenario("estimated", 3)
    loop = build_loop(s)
    sys_ = loop.system
    f = integrators.right_hand_side(sys_)
    jac = integrators.jacobian(f)
    p = loop.p
    rng = np.random.default_rng(4)
    y = np.concatenate([loop.x0 + rng.normal(0, 0.05, sys_.n_state),
                        rng.normal(0, 1, sys_.quad.numel())])

    def rhs(v):
        return np.concatenate([np.asarray(a).ravel() for a in f(1.3, v, p)])

    step = 1e-6 * np.maximum(1.0, np.abs(y))
    fd = np.column_stack([(rhs(y + e) - rhs(y - e)) / (2 * e[i])
                          for i, e in enumerate(np.diag(step))])
    analytic = np.asarray(jac(1.3, y, p))
    np.testing.assert_allclose(analytic, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())
    assert np.all(analytic[:, sys_.n_state:] == 0)          # nothing depends on the integrals
    wrong = analytic.copy()
    wrong[np.unravel_index(np.argmax(np.abs(wrong)), wrong.shape)] *= -1   # a flipped entry fails
    assert not np.allclose(wrong, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


@pytest.mark.parametrize("variant", ["proof", "repaired", "printed"])
def test_compiled_gain_matrices_are_the_casadi_gain_matrix(variant, monkeypatch):
    """K evaluated in C at the storage integral's nodes equals the casadi Function (all four
    entries, column major), and
    V(0) is the same with or without the compiled path."""
    from pvs_verify.numeric.checker import storage_at_start

    s = scenario("kinematic", 2, controller={"variant": variant})
    loop = build_loop(s)
    rng = np.random.default_rng(7)
    xi = np.column_stack([rng.uniform(-300, 300, 50), rng.uniform(40, 400, 50)])
    xi_d, gains = loop.parts["xi_d"], loop.parts["gains"]
    compiled = integrators.gain_matrices(loop, xi)
    expected = np.array([np.asarray(functions().gain_matrix[variant](x, xi_d, gains))
                         .ravel(order="F") for x in xi])
    assert expected.shape == (50, 4) and not expected[:, 1:3].any()     # (55) is diagonal
    np.testing.assert_allclose(compiled, expected, rtol=1e-13, atol=0)
    e0 = (-120.0, -60.0)
    with_c = storage_at_start(loop, e0)
    without = storage_at_start(loop, e0, compiled=False)
    assert with_c[0] == pytest.approx(without[0], rel=1e-14)


@pytest.mark.parametrize("variant", ["proof", "repaired", "printed"])
def test_compiled_feature_loop_is_the_casadi_linearisation(variant, monkeypatch):
    """(A, B) of the loop linearised at the goal, in C, equal the casadi Function's; the
    H-infinity norm is the same either way."""
    from pvs_verify.numeric import linearised

    s = scenario("estimated", 3, controller={"variant": variant})
    A, B = linearised.feature_loop(s)
    A2, B2 = linearised.feature_loop(s, compiled=False)       # functions().feature_loop in casadi
    np.testing.assert_allclose(A, A2, rtol=1e-14, atol=0)
    np.testing.assert_allclose(B, B2, rtol=1e-14, atol=0)
    hinf = linearised.closed_loop_hinf_norm(s)
    assert linearised.closed_loop_hinf_norm(s, compiled=False) == pytest.approx(hinf, rel=1e-12)


def test_cli_names_a_requested_integrator_that_cannot_be_built(tmp_path, monkeypatch, capsys):
    from pvs_verify.cli import main

    _without(monkeypatch, tmp_path, "CC")
    path = tmp_path / "s.toml"
    path.write_text('duration = 1.0\n[simulation]\nintegrator = "bdf"\n')
    assert main(["simulate", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "simulation.integrator" in err and "not found" in err
    path.write_text('duration = 1.0\n[simulation]\nintegrator = "auto"\n')
    assert main(["simulate", "--scenario", str(path)]) == 0          # auto falls back
