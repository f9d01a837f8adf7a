import io

import pytest

from pvs_verify.cli import main
from pvs_verify.model.scenario import Scenario, ScenarioError, from_dict, load_scenario, to_toml


@pytest.mark.parametrize("doc, key", [
    ({"camera": {"fov": 1.0}}, "camera.fov"),
    ({"cam": {}}, "cam"),
    ({"camera": {"f": -850.0}}, "camera.f"),
    ({"camera": {"f": "850"}}, "camera.f"),
    ({"camera": {"D": 0.0}}, "camera.D"),
    ({"camera": {"f": float("nan")}}, "camera.f"),
    ({"controller": {"gains": {"k1": -1.0}}}, "controller.gains.k1"),
    ({"controller": {"gains": {"k9": 1.0}}}, "controller.gains.k9"),
    ({"controller": {"Kc": [70.0]}}, "controller.Kc"),
    ({"controller": {"Kc": [70.0, -4.0]}}, "controller.Kc[1]"),
    ({"controller": {"variant": "best"}}, "controller.variant"),
    ({"controller": {"compensation": {"l_v": 0.0}}}, "controller.compensation.l_v"),
    ({"robot": {"dynamics": "magic"}}, "robot.dynamics"),
    ({"robot": {"pose": [0.0, 0.0, 3.14159]}}, "target.position"),      # target behind
    ({"target": {"position": [1.0, 2.0]}}, "target.position"),          # outside the view
    ({"target": {"position": [0.2, 0.0]}}, "target.position"),          # robot inside target
    ({"duration": True}, "duration"),
    ({"simulation": {"mode": "fast"}}, "simulation.mode"),
])
def test_bad_values_name_their_key(doc, key):
    with pytest.raises(ScenarioError) as exc:
        from_dict(doc)
    assert exc.value.key == key
    assert "\n" not in str(exc.value)


def test_defaults_are_the_paper_and_experiment_1():
    s = from_dict({})
    assert s == Scenario()
    assert s.camera.f == 850.0 and s.camera.D == 0.2 and s.controller.Kc == (70.0, 4.0)
    assert s.controller.gains["k2"] == 15.0 and s.controller.xi_d == (0.0, 270.0)


def test_toml_round_trip(tmp_path):
    s = Scenario().with_(target={"velocity": (0.1, 0.02), "amplitude": 0.2},
                         controller={"variant": "printed"}, estimator={"kind": "alpha-beta"})
    path = tmp_path / "s.toml"
    path.write_text(to_toml(s))
    assert load_scenario(path) == s


def test_cli_bad_scenario_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[camera]\nf = -1.0\n')
    code = main(["simulate", "--scenario", str(path)], out=io.StringIO())
    err = capsys.readouterr().err
    assert code == 2
    assert err.strip().count("\n") == 0
    assert "camera.f: must be a number in [1, 1000000] px, got -1" in err
    assert "Traceback" not in err


def test_cli_unreadable_toml_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[camera\nf = ")
    assert main(["simulate", "--scenario", str(path)], out=io.StringIO()) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_cli_simulate_prints_summary_and_plots(tmp_path):
    out = io.StringIO()
    code = main(["simulate", "--experiment", "1", "--variant", "printed", "--plot",
                 str(tmp_path)], out=out)
    text = out.getvalue()
    assert code == 0
    assert "status 0" in text and "time to converge" in text and "px" in text
    pngs = sorted(p.name for p in tmp_path.iterdir())
    assert pngs == [f"exp1_printed_{k}.png" for k in
                    ("commands", "feature_errors", "relative_posture", "trajectories")]
    assert all((tmp_path / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_cli_simulate_early_stop_exit_1():
    assert main(["simulate", "--experiment", "1"], out=io.StringIO()) == 1


def test_the_docs_scenario_example_loads(tmp_path):
    """The scenario file shown in the docs is a valid file with the documented defaults."""
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "scenario-format.md").read_text()
    blocks = [b.split("```", 1)[0] for b in page.split("```toml\n")[1:]]
    (block,) = [b for b in blocks if "[simulation]" in b]
    path = tmp_path / "readme.toml"
    path.write_text(block)
    s = load_scenario(path)
    assert s.camera.f == 850.0 and s.robot.max_omega == 5.236 and s.estimator.beta == 0.1716


def test_toml_round_trip_of_a_name_with_newline_and_quotes(tmp_path):
    # A newline or quote in a string once produced invalid TOML.
    s = Scenario(name='line one\nline "two" \\ three')
    path = tmp_path / "s.toml"
    path.write_text(to_toml(s))
    assert load_scenario(path) == s


def test_the_start_out_of_view_is_refused_and_many_scenarios_are_checked_together():
    """The stop rule at t = 0: each way it ends a run named with its number; of many
    scenarios (both camera models), the first bad one in their order, as alone."""
    from pvs_verify.model.scenario import validate_initial_geometry
    from pvs_verify.studies.sweep import random_scenario, random_scenarios

    ok = Scenario()
    bad = {"behind": ((-2.0, 0.0), "target behind the camera at t = 0 (z_Tmc = -2 m)"),
           "near": ((0.3, 0.0), "robot reached the target at t = 0 (distance 0.3 m)"),
           "out": ((0.5, 0.2), "target left the field of view at t = 0 (x_m = -340 px, "
                               "image half-width 320 px)")}
    made = {}
    for name, (position, message) in bad.items():
        made[name] = ok.with_(name=name, target={"position": position})
        with pytest.raises(ScenarioError) as info:
            validate_initial_geometry(made[name])
        assert (info.value.key, str(info.value)) == ("target.position",
                                                     f"target.position: {message}")
    validate_initial_geometry(ok)
    validate_initial_geometry()
    silhouette = ok.with_(camera={"model": "silhouette"})
    validate_initial_geometry(ok, silhouette, ok)
    with pytest.raises(ScenarioError, match="reached the target"):
        validate_initial_geometry(ok, silhouette, made["near"], made["behind"])
    with pytest.raises(ScenarioError, match="x_m = -354.2 px"):
        validate_initial_geometry(ok, silhouette.with_(target={"position": (0.5, 0.2)}),
                                  made["behind"])
    # A sweep's batch drawn together: the very scenarios drawn one at a time.
    assert random_scenarios(ok, 3, range(40, 60)) == [random_scenario(ok, 3, i)
                                                      for i in range(40, 60)]


def test_a_copy_of_a_controller_does_not_keep_its_law():
    """``Controller.law`` is kept once asked; a copy with other fields is a new controller
    whose law is its own (its name is the law's label, its formulas the law's name)."""
    from pvs_verify.model.scenario import load_scenario

    s = load_scenario("examples/repaired_prefiltered.toml")
    law = s.controller.law
    assert s.controller.law is law                         # kept
    renamed = s.with_(controller={"name": "mine"})
    assert renamed.controller.law.label == "mine" and law.label == "radial_prefiltered"
    other = s.with_(controller={"K11": s.controller.formulas["K11"] + " + 2*k1"})
    assert other.controller.law != law and other.controller.law.formulas["K11"].endswith("2*k1")
    assert s.controller.law is law
