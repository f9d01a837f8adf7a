"""The H-infinity norm (python-control's, without slycot) against our own level-set iteration
(Bruinsma and Steinbuch, which the tool ran before, kept here as a cross-check), slycot's
linfnorm and known closed forms; our own KYP passivity test against python-control's
``ispassive`` (with cvxopt, the test extra); and inputs that must fail."""

import math

import numpy as np
import pytest

from pvs_verify.numeric.linearised import hinf_norm, passive_state_output


def bruinsma_steinbuch(A, B, rtol=1e-10):
    """H-infinity norm of the stable system x_dot = A x + B w, y = x (C = I, D = 0): our own
    level-set iteration, which the tool ran before it used python-control's, kept as a
    cross-check of it.

    The two-step level-set iteration of Bruinsma & Steinbuch, "A fast algorithm to compute the
    H-infinity-norm of a transfer function matrix", Systems & Control Letters 14 (1990) 287-293,
    after Boyd, Balakrishnan & Kabamba (1989): gamma exceeds sigma_max(G(j w)) at some w iff the
    Hamiltonian [[A, B B^T / gamma], [-C^T C / gamma, -A^T]] has an eigenvalue j w. Each step
    raises the lower bound to the peak of sigma_max(G) at the midpoints of the imaginary
    eigenvalues' intervals; it stops when (1 + 2 rtol) times the bound has none.

    ``inf`` where A has an eigenvalue within 1e-8 of the imaginary axis; ``rtol`` is the
    relative accuracy.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    n = A.shape[0]
    poles = np.linalg.eigvals(A)
    if np.any(np.abs(poles.real) <= 1e-8):
        return math.inf

    def gain(w):
        return np.linalg.svd(np.linalg.solve(1j * w * np.eye(n) - A, B), compute_uv=False)[0]

    # Initial lower bound: G at 0 and at the poles' frequencies (Bruinsma & Steinbuch, step 1).
    candidates = [0.0, *np.abs(poles)]
    lower = max(gain(w) for w in candidates)
    for _ in range(100):
        gamma = (1 + 2 * rtol) * lower
        H = np.block([[A, B @ B.T / gamma], [-np.eye(n) / gamma, -A.T]])
        lam = np.linalg.eigvals(H)
        on_axis = np.sort(lam[np.abs(lam.real) <= 1e-9 * max(1.0, np.abs(lam).max())].imag)
        on_axis = on_axis[on_axis >= 0]
        if len(on_axis) < 2:
            return float(lower)
        mids = (on_axis[:-1] + on_axis[1:]) / 2
        lower = max(lower, max(gain(w) for w in mids))
    raise RuntimeError("H-infinity norm iteration did not converge in 100 steps")


def test_the_cross_check_finds_a_first_order_lags_gain_and_an_oscillators_peak():
    assert bruinsma_steinbuch([[-2.0]], [[3.0]]) == pytest.approx(1.5, rel=1e-9)
    w0, zeta = 3.0, 0.05
    A = np.array([[0.0, 1.0], [-w0 ** 2, -2 * zeta * w0]])
    assert bruinsma_steinbuch(A, np.array([[0.0], [1.0]])) == pytest.approx(
        hinf_norm(A, np.array([[0.0], [1.0]])), rel=1e-9)
    assert bruinsma_steinbuch([[0.0, 1.0], [-1.0, 0.0]], np.eye(2)) == math.inf


@pytest.mark.parametrize("seed", range(8))
def test_hinf_norm_equals_the_own_iteration_to_1e_9_and_every_printed_digit(seed):
    """Random stable systems, 1 to 4 states, poles from 0.05 to 1000 1/s."""
    rng = np.random.default_rng(seed)
    n = 1 + seed % 4
    A = rng.normal(size=(n, n)) * 10 ** rng.uniform(-1, 3)
    A -= (np.linalg.eigvals(A).real.max() + rng.uniform(0.05, 1.0)) * np.eye(n)
    B = rng.normal(size=(n, n))
    ours, theirs = bruinsma_steinbuch(A, B), hinf_norm(A, B)
    assert theirs == pytest.approx(ours, rel=1e-9)
    assert f"{theirs:.4e}" == f"{ours:.4e}"


def test_a_wrong_norm_is_caught_by_the_comparison():
    A, B = np.array([[-2.0]]), np.array([[3.0]])
    assert bruinsma_steinbuch(A, B) != pytest.approx(hinf_norm(A, 1.001 * B), rel=1e-9)


def test_hinf_norm_of_a_first_order_lag_is_its_dc_gain():
    assert hinf_norm([[-2.0]], [[3.0]]) == pytest.approx(1.5, rel=1e-9)


@pytest.mark.slow
def test_hinf_norm_finds_a_resonant_peak():
    # Lightly damped oscillator: peak 1/(2 zeta sqrt(1 - zeta^2)) / w0^2 at w0 sqrt(1 - 2 zeta^2).
    w0, zeta = 3.0, 0.05
    A = np.array([[0.0, 1.0], [-w0 ** 2, -2 * zeta * w0]])
    B = np.array([[0.0], [1.0]])
    peak_x1 = 1 / (2 * zeta * math.sqrt(1 - zeta ** 2)) / w0 ** 2
    value = hinf_norm(A, B)
    # y = x: the peak of |(1, jw)| / |den| is above that of x1 alone.
    dense = max(np.linalg.norm(np.linalg.solve(1j * w * np.eye(2) - A, B))
                for w in np.linspace(0, 10, 200001))
    assert value >= peak_x1
    assert value == pytest.approx(dense, rel=1e-6)


def test_hinf_norm_is_infinite_on_the_imaginary_axis():
    assert hinf_norm([[0.0, 1.0], [-1.0, 0.0]], np.eye(2)) == math.inf


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.reference
def test_hinf_norm_agrees_with_python_control(seed):
    control = pytest.importorskip("control")
    pytest.importorskip("slycot")
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3))
    A -= (np.linalg.eigvals(A).real.max() + rng.uniform(0.05, 1.0)) * np.eye(3)
    B = rng.normal(size=(3, 3))
    expected = control.linfnorm(control.ss(A, B, np.eye(3), np.zeros((3, 3))))[0]
    assert hinf_norm(A, B) == pytest.approx(expected, rel=1e-8)


def test_passivity_of_a_mechanical_system_and_its_failures():
    H, F = np.diag([0.3, 0.02]), np.diag([1.0, 0.5])
    H_inv = np.linalg.inv(H)
    assert passive_state_output(-H_inv @ F, H_inv)
    # Negative damping: not passive.
    assert not passive_state_output(-H_inv @ -F, H_inv)
    # B^-1 not symmetric: P B = I has no symmetric solution.
    assert not passive_state_output(-np.eye(2), np.array([[1.0, 0.5], [0.0, 1.0]]))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.reference
def test_passivity_agrees_with_python_control(seed):
    control = pytest.importorskip("control")
    pytest.importorskip("cvxopt")
    rng = np.random.default_rng(seed)
    H = np.diag(rng.uniform(0.1, 2.0, 2))
    F = rng.normal(size=(2, 2)) + (0.8 if seed % 2 else -0.3) * np.eye(2)
    A, B = -np.linalg.inv(H) @ F, np.linalg.inv(H)
    expected = bool(control.ispassive(control.ss(A, B, np.eye(2), np.zeros((2, 2)))))
    assert passive_state_output(A, B) == expected


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("variant", ["proof", "printed"])
def test_the_loops_norm_and_poles_are_the_old_codes(n, variant):
    """The numbers the l2.gain detail prints, on the paper's experiments: python-control's norm
    equals the own iteration's to 1e-9 and in every printed digit; the StateSpace's poles are
    the eigenvalues of the linearised loop."""
    from pvs_verify.model.experiments import experiment
    from pvs_verify.numeric.linearised import (closed_loop_hinf_norm, feature_loop,
                                               feature_loop_eigenvalues, state_space)

    s = experiment(n).with_(controller={"variant": variant})
    A, B = feature_loop(s)
    new, old = closed_loop_hinf_norm(s), bruinsma_steinbuch(A, B)
    assert new == pytest.approx(old, rel=1e-9) and f"{new:.4e}" == f"{old:.4e}"
    poles = np.sort_complex(state_space(A, B).poles())
    assert np.allclose(poles, np.sort_complex(feature_loop_eigenvalues(s)), rtol=1e-12)


def test_a_kept_norm_is_used_again_and_a_damaged_one_is_computed_again(tmp_path, monkeypatch):
    """kept_hinf_norm computes with python-control once, then reads the cache entry; an entry
    whose content no longer matches its seal (or a seal of another key) is not believed."""
    from pvs_verify.numeric import linearised

    monkeypatch.setenv("PVS_VERIFY_CACHE", str(tmp_path))
    A, B = np.array([[-2.0, 0.5], [0.0, -3.0]]), np.array([[3.0], [1.0]])
    calls = []
    real = linearised.hinf_norm

    def counted(*args):
        calls.append(args)
        return real(*args)

    monkeypatch.setattr(linearised, "hinf_norm", counted)
    first = linearised.kept_hinf_norm(A, B)
    assert first == real(A, B) and len(calls) == 1
    assert linearised.kept_hinf_norm(A, B) == first and len(calls) == 1       # from the cache
    (entry,) = (tmp_path / "linear").glob("hinf_*.json")
    entry.write_text(entry.read_text().replace(repr(first), "1.0"))             # damaged
    assert linearised.kept_hinf_norm(A, B) == first and len(calls) == 2
    assert linearised.kept_hinf_norm(A, 2 * B) == pytest.approx(2 * first, rel=1e-9)
    assert len(calls) == 3                                                     # another key


def test_a_run_that_meets_a_kept_loop_does_not_import_python_control():
    """The second of two runs on the same loop (the suite's cache folder: the first keeps the
    norm, if no earlier run did) takes it from the cache, without python-control."""
    import subprocess
    import sys

    code = ("import sys; from pvs_verify import closed_loop_hinf_norm, experiment; "
            "print(repr(closed_loop_hinf_norm(experiment(2)))); print('control' in sys.modules)")
    first, second = (subprocess.run([sys.executable, "-c", code], capture_output=True,
                                    text=True, check=True).stdout.split() for _ in range(2))
    assert second == [first[0], "False"]
