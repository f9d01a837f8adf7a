"""The simulator: model rates against finite differences, the casadi controller against an
independent numpy evaluation, the experiments' behaviour with the paper's gains, alpha-beta."""

import numpy as np
import pytest

from pvs_verify.model.experiments import experiment
from pvs_verify.model.casadi_functions import functions
from pvs_verify.model.scenario import Scenario, ScenarioError, from_dict
from pvs_verify.numeric.simulation import alpha_beta_arrays, convergence_time, simulate

PAPER = dict(k1=0.25, k2=15.0, a1=70.0, a2=100.0, b1=20.0, b2=30.0, c1=30.0, c2=20.0)
THETA = np.array([0.2604, 0.2509, -0.000499, 0.9965, 0.00263, 1.0768])


def test_feature_rate_matches_finite_differences_with_both_moving():
    """casadi's xi_dot = J mu + J_T v_T (14) along a run against differences of the features."""
    s = experiment(3).with_(simulation={"output_step": 0.01}, duration=20.0)
    r = simulate(s)
    assert r.success
    fn = functions()
    model = np.array([np.asarray(fn.image_jacobian(xi, [850, 0.2])[0]) @ mu
                      + np.asarray(fn.image_jacobian(xi, [850, 0.2])[1]) @ vt
                      for xi, mu, vt in zip(r.xi, r.mu, r.v_T)]).reshape(-1, 2)
    fd = np.gradient(r.xi, r.t, axis=0, edge_order=2)
    scale = np.abs(model).max(axis=0)
    # Central differences at dt = 0.01 s: error ~ dt^2 xi''' / 6, far below 1 % of the peak rate.
    assert np.all(np.abs(fd[5:-5] - model[5:-5]).max(axis=0) < 1e-2 * scale)
    assert np.all(np.abs(r.v_T).max(axis=0) > 0.01)    # the target really moves in the camera frame


def numpy_kinematic(xi, xi_d, v_T, f, D, g, Kc, variant):
    """(23) with (16), (55), and either J^T K xi~ (21) or (56), written out in numpy."""
    xm, dm = xi
    e = xi - xi_d
    J = np.array([[dm * xm / (f * D), (f ** 2 + xm ** 2) / f], [dm ** 2 / (D * f), dm * xm / f]])
    JT = np.array([[dm / D, -dm * xm / (D * f)], [0.0, -dm ** 2 / (D * f)]])
    K1 = g["k1"] / ((g["a1"] + abs(e[0])) * (g["b1"] + dm) * (g["c1"] + abs(xm) ** 2))
    K2 = g["k2"] / ((g["a2"] + abs(e[1])) * (g["b2"] + dm ** 2) * (g["c2"] + abs(xm)))
    if variant == "proof":
        v = J.T @ np.array([K1 * e[0], K2 * e[1]])
    else:
        v = np.array([dm * xm / (f * D) * K1 * e[0] + dm ** 2 / (f * D) * K2 * e[1],
                      (f ** 2 + xm ** 2) / D * K1 * e[0] + dm * xm / f * K2 * e[1]])
    return -np.diag(Kc) @ v - np.linalg.solve(J, JT) @ v_T, v


def numpy_compensation(mu, mu_ref, mu_ref_dot, th, lv, kv, lw, kw):
    """(30)-(32) with H, C, F of (29)."""
    v, w = mu
    H = np.diag(th[:2])
    C = np.array([[0.0, -th[2] * w], [th[2] * w, 0.0]])
    F = np.diag([th[3], th[5] + (th[4] - th[2]) * v])
    e = mu - mu_ref
    T = np.array([lv * np.tanh(kv / lv * e[0]), lw * np.tanh(kw / lw * e[1])])
    return H @ mu_ref_dot + C @ mu_ref + F @ mu_ref - T


@pytest.mark.parametrize("variant", ["proof", "printed"])
def test_casadi_controller_matches_numpy(variant):
    fn = functions()
    rng = np.random.default_rng(7)
    for _ in range(200):
        xi = np.array([rng.uniform(-320, 320), rng.uniform(20, 600)])
        xi_d = np.array([rng.uniform(-50, 50), rng.uniform(100, 300)])
        v_T = rng.uniform(-1, 1, 2)
        f, D = rng.uniform(300, 1500), rng.uniform(0.05, 0.5)
        g = {k: v * rng.uniform(0.5, 2.0) for k, v in PAPER.items()}
        Kc = rng.uniform(1, 100, 2)
        mu_ref, v = fn.kinematic[variant](xi, xi_d, v_T, [f, D], list(g.values()), Kc)
        want_mu, want_v = numpy_kinematic(xi, xi_d, v_T, f, D, g, Kc, variant)
        np.testing.assert_allclose(np.asarray(v).ravel(), want_v, rtol=1e-12, atol=1e-300)
        np.testing.assert_allclose(np.asarray(mu_ref).ravel(), want_mu, rtol=1e-10)
        mu, ref, ref_dot = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-2, 2, 2)
        comp = rng.uniform(0.005, 0.5, 4)
        got = fn.compensation(mu, ref, ref_dot, THETA, comp)
        np.testing.assert_allclose(np.asarray(got).ravel(),
                                   numpy_compensation(mu, ref, ref_dot, THETA, *comp), rtol=1e-12)


@pytest.mark.slow
def test_continuous_simulation_matches_the_scipy_reference():
    from pvs_verify.numeric.scipy_reference import solve_reference

    s = experiment(2).with_(duration=10.0, simulation={"output_step": 0.5})
    r = simulate(s)
    ref = solve_reference(s, t_eval=r.t)
    assert np.abs(ref.y.T - r.state).max() < 1e-6


# Behaviour with the paper's gains, as observed and explained in docs/simulate.md.

def test_exp1_proof_variant_stalls_and_loses_the_target():
    """J^T K xi~ with (55): the bearing term is ~1/x_m^2 weak, so |omega| stays < 3e-4 rad/s;
    the slow forward motion (<= 0.015 m/s) pushes the target out of view before 40 s."""
    r = simulate(experiment(1))
    assert r.status == 1 and not r.success
    assert 30.0 < r.t[-1] < 40.0
    assert np.abs(r.mu[:, 1]).max() < 3e-4 and np.abs(r.mu[:, 0]).max() < 0.02


@pytest.mark.parametrize("number, t_max", [(1, 10.0), (2, 12.0), (3, 12.0)])
def test_printed_variant_converges_in_the_continuous_loop(number, t_max):
    r = simulate(experiment(number).with_(controller={"variant": "printed"}))
    assert r.success
    assert convergence_time(r) < t_max
    assert np.abs(r.xi_tilde[-1]).max() < 0.5


@pytest.mark.parametrize("number", [2, 3])
def test_proof_variant_lags_a_moving_target(number):
    """The feed-forward keeps the target in view, but the weak bearing gain leaves ~150 px."""
    r = simulate(experiment(number))
    assert r.success
    assert 100 < abs(r.xi_tilde[-1, 0]) < 200
    assert np.isnan(convergence_time(r))


def test_printed_variant_is_unstable_when_sampled():
    """(56) has a bearing loop rate of ~1e4 1/s at the goal: a 10 Hz loop diverges at once."""
    r = simulate(experiment(1).with_(controller={"variant": "printed"},
                                     simulation={"mode": "sampled"}))
    assert r.status == 1 and r.t[-1] < 1.0


def test_goal_eigenvalues_explain_the_sampled_instability():
    from pvs_verify.numeric.linearised import feature_loop_eigenvalues

    proof = feature_loop_eigenvalues(experiment(1))
    printed = feature_loop_eigenvalues(experiment(1).with_(controller={"variant": "printed"}))
    assert np.all(np.real(proof) < 0) and np.abs(proof).max() < 2.0
    fastest = np.abs(printed).max()
    assert 4000 < fastest < 6000           # ~ f/D = 4250 times the proof's bearing rate
    assert fastest * experiment(1).controller.period > 2   # forward Euler at 10 Hz is unstable


def test_sampled_proof_matches_continuous_proof():
    """The proof variant's loop is slow, so sampling at 10 Hz changes little."""
    s = experiment(2).with_(duration=20.0)
    rc = simulate(s)
    rs = simulate(s.with_(simulation={"mode": "sampled"}))
    assert abs(rc.xi_tilde[-1, 0] - rs.xi_tilde[-1, 0]) < 2.0
    assert abs(rc.xi_tilde[-1, 1] - rs.xi_tilde[-1, 1]) < 2.0


def test_ideal_dynamics_and_silhouette_camera_run():
    r = simulate(experiment(1).with_(controller={"variant": "printed"},
                                     robot={"dynamics": "ideal"}, camera={"model": "silhouette"}))
    assert r.success and convergence_time(r) < 10
    d, _ = r.relative
    assert d[-1] > 0.63          # the silhouette looks wider, so the robot stops further away


def test_alpha_beta_converges_to_a_constant_velocity():
    x, v = np.zeros(2), np.zeros(2)
    vel, T = np.array([0.3, -0.1]), 0.05
    for k in range(1, 400):
        x, v = alpha_beta_arrays(x, v, vel * k * T, T, 0.5, 0.1716)
    np.testing.assert_allclose(v, vel, rtol=1e-9)


def test_alpha_beta_in_the_loop_tracks_the_target_velocity():
    s = experiment(2).with_(duration=30.0, estimator={"kind": "alpha-beta"},
                            simulation={"mode": "sampled"})
    r = simulate(s)
    assert r.success
    np.testing.assert_allclose(r.v_T_used[-1], r.v_T[-1], atol=2e-3)


@pytest.mark.parametrize("alpha, beta", [(2.5, 0.1), (0.5, 3.5), (0.0, 0.1), (1.0, 0.0)])
def test_bad_alpha_beta_gains_are_rejected(alpha, beta):
    with pytest.raises(ScenarioError, match="estimator"):
        from_dict({"estimator": {"alpha": alpha, "beta": beta}})


def test_noise_is_seeded():
    s = experiment(2).with_(duration=3.0, camera={"noise": 1.0, "seed": 4},
                            simulation={"mode": "sampled"})
    a, b = simulate(s), simulate(s)
    np.testing.assert_array_equal(a.xi_meas, b.xi_meas)
    assert np.abs(a.xi_meas - a.xi).max() > 0.5


def test_target_reaching_the_robot_is_a_clear_status_not_a_crash():
    """A target charging at 2 m/s outruns the Pioneer's 1.2 m/s limit: status 3, no exception."""
    s = Scenario(duration=10.0).with_(target={"position": (1.5, 0.0), "velocity": (-2.0, 0.0)},
                                      robot={"limits": True}, simulation={"mode": "sampled"})
    r = simulate(s)
    assert r.status == 3 and not r.success
    assert r.message == "robot reached the target"
    assert np.abs(r.mu_r[:, 0]).max() <= 1.2


def test_geometry_status_finds_the_first_bad_point_and_its_cause():
    from pvs_verify.model.geometry import first_stop
    from pvs_verify.model.scenario import Scenario

    s = Scenario()
    half = s.camera.image_width / 2

    def _geometry_status(s, cam, xi):
        return first_stop(cam, xi, s.camera.D, s.camera.image_width)
    n = 6
    cam = np.tile([0.0, 2.0], (n, 1))
    xi = np.tile([0.0, 100.0], (n, 1))
    assert _geometry_status(s, cam, xi) == (None, 0)
    out = xi.copy()
    out[4, 0] = half + 1                                     # out of the image at 4
    assert _geometry_status(s, cam, out) == (4, 1)
    near = cam.copy()
    near[3] = [0.0, 0.01]                                    # collision at 3, before it
    assert _geometry_status(s, near, out) == (3, 3)
    behind = near.copy()
    behind[3] = [0.0, -0.01]                                 # behind the camera and close: 2 first
    assert _geometry_status(s, behind, out) == (3, 2)
