"""The compiled sampled-data loop agrees with the Python reference loop frame by frame, within
the plant's integration error (RK4 against cvodes), in every structure and with noise, the
alpha-beta filter and the command limits; and the comparison fails on a wrong loop."""

import numpy as np
import pytest

from pvs_verify.model.experiments import experiment
from pvs_verify.numeric.simulation import simulate

SAMPLED = {"simulation": {"mode": "sampled"}}
CASES = {
    "exp2 proof, alpha-beta, noise, limits": experiment(2).with_(
        duration=20.0, camera={"noise": 1.0, "seed": 3}, estimator={"kind": "alpha-beta"},
        robot={"limits": True}, **SAMPLED),
    "exp3 repaired": experiment(3).with_(duration=20.0, controller={"variant": "repaired"},
                                         **SAMPLED),
    "exp1 printed (diverges, stops early)": experiment(1).with_(
        controller={"variant": "printed"}, **SAMPLED),
    "exp2 ideal robot, silhouette camera": experiment(2).with_(
        duration=10.0, robot={"dynamics": "ideal"}, camera={"model": "silhouette"}, **SAMPLED),
}


def differences(a, b):
    """Largest differences between two sampled runs per signal, relative to the signal's
    largest magnitude in ``b`` (after checking the frame counts and statuses)."""
    assert len(a.t) == len(b.t) and a.status == b.status, (len(a.t), len(b.t))

    def rel(x, y):
        return float(np.max(np.abs(x - y)) / max(float(np.max(np.abs(y))), 1e-300))

    out = {"state": rel(a.state, b.state)}
    for name in ("xi", "xi_meas", "mu", "mu_ref", "mu_r", "v_xi", "v_T_used", "mu_ref_dot"):
        out[name] = rel(a.signals[name], b.signals[name])
    return out


@pytest.mark.parametrize("name", CASES)
def test_the_compiled_loop_is_the_reference_loop_within_the_plant_error(name):
    s = CASES[name]
    reference, compiled = simulate(s), simulate(s, compiled=True)
    d = differences(compiled, reference)
    assert max(d.values()) < 1e-6, d
    assert compiled.loop.startswith("compiled")


def test_the_comparison_fails_on_a_wrong_loop():
    s = CASES["exp3 repaired"]
    wrong = s.with_(controller={"gains": {**s.controller.gains,
                                          "k1": 1.001 * s.controller.gains["k1"]}})
    d = differences(simulate(wrong, compiled=True), simulate(s))
    assert max(d.values()) > 1e-6, d


def test_a_replacement_controller_needs_the_python_loop():
    with pytest.raises(ValueError, match="Python sampled loop"):
        simulate(CASES["exp3 repaired"], controller=object(), compiled=True)


def _inputs(s):
    """The compiled run of ``s`` and the inputs ``run_sampled`` gives it, the pixel noise
    drawn anew (so that every frame's noise is a number, whatever the scenario's)."""
    from pvs_verify.compiled import sampled_loop

    lib, (carry0, k, _, p) = sampled_loop._run_inputs(s)
    # Dense, so that run_sampled takes the buffer call (not its fallback).
    assert all(lib.sparsity_in(i).is_dense() for i in range(lib.n_in()))
    assert all(lib.sparsity_out(i).is_dense() for i in range(lib.n_out()))
    return lib, (carry0, k, np.random.default_rng(7).normal(0, 1, (len(k), 2)), p)


@pytest.mark.parametrize("name", ["exp2 proof, alpha-beta, noise, limits",
                                  "exp2 ideal robot, silhouette camera"])
def test_the_buffer_call_gives_the_ordinary_calls_rows_bit_for_bit(name):
    from pvs_verify.compiled import sampled_loop

    lib, (carry0, k, noise, p) = _inputs(CASES[name])
    _, rows = lib(carry0, k[None, :], noise.T, np.asarray(p).T)
    called = sampled_loop._called(lib, carry0, k, noise, p)
    assert called.shape == (len(k), lib.size1_out(1))
    assert np.array_equal(called, np.asarray(rows).T)
    # A row out of place is seen: the frames' order matters (the filter carries state).
    swapped = noise.copy()
    swapped[[3, 4]] = swapped[[4, 3]]
    assert not np.array_equal(sampled_loop._called(lib, carry0, k, swapped, p), called)


def test_the_buffer_call_refuses_an_input_of_the_wrong_shape():
    from pvs_verify.compiled import sampled_loop

    lib, (carry0, k, noise, p) = _inputs(CASES["exp3 repaired"])
    with pytest.raises(ValueError, match="input noise has shape"):
        sampled_loop._called(lib, carry0, k, noise[:-1], p)
    with pytest.raises(ValueError, match=r"input noise has shape \(2, \d+\).*one row a frame"):
        sampled_loop._called(lib, carry0, k, noise.T, p)        # casadi's layout, transposed


def test_a_run_with_a_structural_zero_is_called_the_ordinary_way():
    """The buffers hold a matrix's nonzeros only: rows with a structural zero (here a whole
    row of them, between two rows of numbers) come out dense, as the ordinary call gives them,
    not packed."""
    import casadi as ca

    from pvs_verify.compiled import sampled_loop

    frames = 5
    carry, k = ca.MX.sym("carry", 2), ca.MX.sym("k", 1, frames)
    noise, p = ca.MX.sym("noise", 2, frames), ca.MX.sym("p", 3, frames)
    rows = ca.vertcat(k + carry[0], ca.MX(1, frames), noise[0, :] * p[1, :])
    lib = ca.Function("f", [carry, k, noise, p], [ca.repmat(carry, 1, frames), rows])
    assert not lib.sparsity_out(1).is_dense()
    rng = np.random.default_rng(0)
    args = (np.array([1.5, 2.0]), np.arange(frames, dtype=float),
            rng.normal(size=(frames, 2)), rng.normal(size=(frames, 3)))
    called = sampled_loop._called(lib, *args)
    expected = np.column_stack([args[1] + 1.5, np.zeros(frames), args[2][:, 0] * args[3][:, 1]])
    assert called.shape == (frames, 3)
    assert np.array_equal(called, expected)
