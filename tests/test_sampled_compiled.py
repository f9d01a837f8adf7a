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
