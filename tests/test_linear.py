"""Our own H-infinity norm and passivity test against python-control (with slycot and cvxopt, the
test extra), against known closed forms, and on inputs that must fail."""

import math

import numpy as np
import pytest

from pvs_verify.numeric.linearised import hinf_norm, passive_state_output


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
