"""One parameter layout (``closed_loop.ParameterLayout``) read by the continuous loop, the
sampled loop and the generated C; a block whose length changes in one place is caught; the
typed records of the lower layers (the integrals, the integrator's counters, a run's records)
behave as the mappings their callers read."""

import re
import shutil

import casadi as ca
import numpy as np
import pytest

from pvs_verify.model import closed_loop
from pvs_verify.model.casadi_functions import functions
from pvs_verify.model.choices import Structure
from pvs_verify.model.closed_loop import (INTEGRAL_NAMES, PARAMETER_LAYOUT, PLANT_LAYOUT,
                                          Integrals, ParameterLayout, layout, layout_problems,
                                          parameter_vector, parameters)
from pvs_verify.model.experiments import experiment


def test_pack_and_unpack_are_inverse_for_numpy_and_casadi():
    s = experiment(2)
    blocks = layout(s.controller.law)
    parts = parameters(s)
    p = blocks.pack(parts)
    assert p.shape == (blocks.size,) and blocks.size == sum(n for _, n in blocks)
    for name, values in blocks.unpack(p).items():
        np.testing.assert_array_equal(values, parts[name])
        assert blocks.offset(name) == blocks.slices[name].start
    for kind in (ca.SX, ca.MX):
        sym = blocks.symbol("p", kind)
        split = blocks.unpack(sym)
        assert [split[name].numel() for name in blocks.names] == [n for _, n in blocks]
        again = blocks.pack_symbols(split)
        f = ca.Function("f", [sym], [again])
        np.testing.assert_array_equal(np.asarray(f(p)).ravel(), p)


def test_a_block_of_another_length_or_a_missing_block_is_refused():
    s = experiment(2)
    blocks = layout(s.controller.law)
    parts = parameters(s)
    with pytest.raises(ValueError, match="'theta' has 5 numbers, its layout 6"):
        blocks.pack({**parts, "theta": parts["theta"][:5]})
    with pytest.raises(ValueError, match="missing \\['t0'\\]"):
        blocks.pack({k: v for k, v in parts.items() if k != "t0"})
    with pytest.raises(ValueError, match="its layout 33"):
        blocks.unpack(np.zeros(blocks.size - 1))
    with pytest.raises(ValueError, match="another length"):
        PLANT_LAYOUT.pack_symbols({"mu_r": ca.SX.sym("m", 3), "theta": ca.SX.sym("t", 6)})
    with pytest.raises(ValueError, match="twice"):
        ParameterLayout((("a", 1), ("a", 2)))
    with pytest.raises(ValueError, match="positive"):
        ParameterLayout((("a", 0),))


def test_a_layout_that_disagrees_with_the_functions_is_reported():
    fn = functions()
    law = experiment(2).controller.law
    used = (fn.features, fn.kinematic[law], fn.step[law], fn.dynamics, fn.compensation)
    assert layout_problems(layout(law), used) == []
    assert layout_problems(PLANT_LAYOUT, (fn.dynamics,)) == []
    wrong = layout(law).with_length("theta", 5)
    problems = layout_problems(wrong, used)
    assert problems and all("'theta' has 6 numbers, the parameter layout 5" in p
                            for p in problems)
    assert layout_problems(layout(law).with_length("gains", 9), used)


def test_the_loops_refuse_a_layout_resized_in_one_place(monkeypatch):
    """The continuous loop, the plant and the sampled loop read the one layout, and check it
    against the Functions before building: a block resized there is an error, not a run."""
    from pvs_verify.compiled import sampled_loop

    monkeypatch.setattr(closed_loop, "PARAMETER_LAYOUT",
                        PARAMETER_LAYOUT.with_length("compensation", 3))
    with pytest.raises(ValueError, match="'compensation' has 4 numbers"):
        closed_loop.system.__wrapped__(Structure())
    with pytest.raises(ValueError, match="'compensation' has 4 numbers"):
        sampled_loop.frame_function(experiment(2).with_(simulation={"mode": "sampled"}))
    monkeypatch.setattr(closed_loop, "PLANT_LAYOUT", PLANT_LAYOUT.with_length("theta", 7))
    monkeypatch.setattr(closed_loop, "PARAMETER_LAYOUT", PARAMETER_LAYOUT)
    with pytest.raises(ValueError, match="'theta' has 6 numbers"):
        closed_loop.plant.__wrapped__(Structure().dynamics)


def test_the_continuous_loop_the_sampled_loop_and_the_c_share_the_layout(tmp_path):
    from pvs_verify.compiled import sampled_loop
    from pvs_verify.compiled.codegen import parameters_header

    s = experiment(2)
    blocks = layout(s.controller.law)
    assert closed_loop.system(closed_loop.structure(s)).p.numel() == blocks.size
    assert closed_loop.system(closed_loop.structure(s)).layout == blocks
    frame = sampled_loop.frame_layout(s.controller.law)
    assert frame.blocks[:-1] == blocks.blocks and frame.names[-1] == "frame"
    sampled = s.with_(simulation={"mode": "sampled"})
    assert sampled_loop.frame_function(sampled).numel_in(3) == frame.size
    # The numbers of pvs_params.h: its defines are the layout's, its array parameter_vector.
    header = parameters_header(s, "a test")
    defines = dict(re.findall(r"#define (PVS_\w+) (\d+)\n", header))
    assert int(defines["PVS_N_PARAMETERS"]) == blocks.size
    for name, n in blocks:
        assert int(defines[f"PVS_{name.upper()}_OFFSET"]) == blocks.offset(name)
        assert int(defines[f"PVS_{name.upper()}_LENGTH"]) == n
    body = header.split("PVS_PARAMETERS[PVS_N_PARAMETERS] = {")[1].split("};")[0]
    numbers = [float(x) for x in re.sub(r"/\*.*?\*/", "", body).replace(",", " ").split()]
    np.testing.assert_array_equal(numbers, parameter_vector(s))


@pytest.mark.needs_cc
@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                    reason="no C compiler")
def test_the_closed_loop_program_refuses_a_header_of_another_layout(tmp_path):
    from pvs_verify.compiled.codegen import generate
    from pvs_verify.numeric import c_closed_loop

    generate(str(tmp_path), experiment(2))
    c_closed_loop.build_program(tmp_path)                       # as generated: it builds
    params = tmp_path / "pvs_params.h"
    params.write_text(params.read_text().replace("#define PVS_THETA_LENGTH 6",
                                                 "#define PVS_THETA_LENGTH 5"))
    with pytest.raises(c_closed_loop.ClosedLoopError, match="another length"):
        c_closed_loop.build_program(tmp_path)


def test_the_integrals_are_a_record_and_a_mapping():
    Q = np.arange(21.0).reshape(3, 7)
    q = Integrals.of_columns(Q)
    assert tuple(q) == INTEGRAL_NAMES and len(q) == 7
    np.testing.assert_array_equal(q.w_sq, Q[:, 5])
    np.testing.assert_array_equal(q["w_sq"], Q[:, 5])
    np.testing.assert_array_equal(q.columns(), Q)
    # The columns are views of the table, made once: the same array however it is read.
    assert q.w_sq is q["w_sq"] and np.shares_memory(q.w_sq, Q)
    assert Integrals(*Q.T).columns().tolist() == Q.tolist()
    with pytest.raises(TypeError, match="7 arrays"):
        Integrals(*Q.T[:6])
    with pytest.raises(KeyError):
        q["supplied"]
    with pytest.raises(ValueError, match="7 columns"):
        Integrals.of_columns(Q[:, :6])


def test_the_counters_are_a_read_only_mapping():
    from pvs_verify.compiled.integrators import IntegratorStats
    from pvs_verify.model.choices import Integrator

    stats = IntegratorStats(Integrator.DOP853, ("nsteps", "stiff"), (12, 1))
    assert stats["nsteps"] == 12 and stats.get("stiff") == 1 and stats.get("njev") is None
    assert stats.get("njev", 0) == 0 and stats.get("stiff", 0) == 1
    assert stats.as_dict() == {"nsteps": 12, "stiff": 1}
    with pytest.raises(ValueError):
        IntegratorStats(Integrator.DOP853, ("nsteps",), (1, 2))


def test_a_run_s_records_are_typed_fields_and_a_read_only_view():
    """... and they go to another process and back (pickled) unchanged."""
    import pickle

    from pvs_verify.numeric.simulation import simulate_continuous

    r = simulate_continuous(experiment(1).with_(duration=2.0), full=False)
    again = pickle.loads(pickle.dumps(r))
    np.testing.assert_array_equal(again.integrals.columns(), r.integrals.columns())
    assert again.stats.as_dict() == r.stats.as_dict() and again.stats.method == r.stats.method
    assert pickle.loads(pickle.dumps(layout(r.scenario.controller.law))) == \
        layout(r.scenario.controller.law)
    with pytest.raises(AttributeError, match="read-only"):
        r.integrals.w_sq = r.integrals.v_w              # type: ignore[misc]
    assert r.integrator == "bdf" and r.rtol == r.scenario.simulation.rtol
    assert isinstance(r.integrals, Integrals) and r.stats is not None
    assert r.extra["integrals"] is r.integrals and r.extra["stats"]["nsteps"] > 0
    assert "note" not in r.extra and "loop" not in r.extra
    with pytest.raises(TypeError):
        r.extra["integrator"] = "cvodes"                 # type: ignore[index]


def test_a_loops_numbers_are_made_once_read_only_and_follow_every_field_they_come_from():
    """The parameter vector and the output grid are shared by the loops made of the same
    numbers (a scenario's three settings), read-only, and a change of any number they are made
    of gives other numbers (the memo is keyed by all of them)."""
    from pvs_verify.model.numeric_claims import SETTINGS
    from pvs_verify.model.scenario import Scenario

    s = Scenario()
    loops = [closed_loop.build_loop(s.with_(**setting.overrides))
             for setting in SETTINGS.values()]
    assert loops[0].p is loops[1].p is loops[2].p and loops[0].grid is loops[2].grid
    for a in (loops[0].p, loops[0].grid, *loops[0].parts.values()):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0
    parts = closed_loop.parameters(s)
    parts["camera"] = None                      # the caller's own dict: the memo is untouched
    assert closed_loop.parameters(s)["camera"] is not None
    changes = [{"camera": {"f": 500.0}}, {"camera": {"D": 0.3}}, {"camera": {"period": 0.05}},
               {"controller": {"xi_d": (10.0, 260.0)}}, {"controller": {"Kc": (60.0, 5.0)}},
               {"controller": {"gains": {**s.controller.gains,
                                         "k1": 1.5 * s.controller.gains["k1"]}}},
               {"controller": {"compensation": {**s.controller.compensation,
                                                next(iter(s.controller.compensation)): 0.5}}},
               {"target": {"velocity": (0.1, 0.2)}}, {"target": {"amplitude": 0.3}},
               {"estimator": {"alpha": 0.4}}, {"estimator": {"beta": 0.2}}]
    base = closed_loop.build_loop(s).p
    for change in changes:
        other = closed_loop.build_loop(s.with_(**change))
        assert not np.array_equal(other.p, base), change
        assert np.array_equal(other.p, closed_loop.layout(other.scenario.controller.law).pack(
            closed_loop.parameters(other.scenario))), change
