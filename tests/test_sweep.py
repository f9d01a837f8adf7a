"""Sweeps: reproducible from the seed, worst cases that reproduce, falsification, Dask."""

import io

import pytest

from pvs_verify.cli import main
from pvs_verify.passivity import check_scenario
from pvs_verify.scenario import Scenario, load
from pvs_verify.sweep import random_scenario, run_sweep, search

BASE = Scenario(duration=10.0)
IDS = ["ineq.22", "ineq.26", "conv.error"]


def test_random_scenarios_depend_only_on_seed_and_index():
    assert random_scenario(BASE, 7, 3) == random_scenario(BASE, 7, 3)
    assert random_scenario(BASE, 7, 3) != random_scenario(BASE, 7, 4)
    assert random_scenario(BASE, 7, 3) != random_scenario(BASE, 8, 3)


def test_sweep_is_reproducible_and_its_worst_case_reproduces(tmp_path):
    a = run_sweep(3, 11, BASE, IDS, workers=1, out_dir=tmp_path, progress=None)
    b = run_sweep(3, 11, BASE, IDS, workers=2, progress=None)
    assert a.counts == b.counts
    assert {k: v[0] for k, v in a.worst.items()} == {k: v[0] for k, v in b.worst.items()}
    assert sum(a.counts["ineq.22"].values()) == 3
    margin, _, _, _ = a.worst["ineq.22"]
    again = check_scenario(load(tmp_path / "worst_ineq.22.toml"), ["ineq.22"])[0]
    assert again.margin == margin


def test_search_finds_a_counterexample_for_the_printed_variant(tmp_path):
    base = BASE.with_(controller={"variant": "printed"})
    margin, scenario, evals = search("ineq.26", base, seed=0, maxiter=1, popsize=1,
                                     out_dir=tmp_path)
    assert margin < 0 and evals >= 6
    written = load(tmp_path / "counterexample_ineq.26.toml")
    assert check_scenario(written, ["ineq.26"])[0].status == "fail"


def test_sweep_cli_counts_and_exit_code(tmp_path):
    out = io.StringIO()
    code = main(["sweep", "--n", "2", "--seed", "1", "--duration", "10", "--workers", "1",
                 "--id", "conv.error", "--out", str(tmp_path)], out=out)
    assert code == 1                          # the proof variant never converges in 10 s
    assert "conv.error" in out.getvalue() and (tmp_path / "worst_conv.error.toml").exists()


def test_sweep_cli_bad_values_exit_2():
    assert main(["sweep", "--n", "0"], out=io.StringIO()) == 2
    assert main(["sweep", "--search", "ineq.99"], out=io.StringIO()) == 2


def test_sweep_on_a_dask_local_cluster_matches_the_local_run():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None, processes=True) as cluster:
        remote = run_sweep(2, 4, BASE, IDS, dask_address=cluster.scheduler_address,
                           progress=None)
    local = run_sweep(2, 4, BASE, IDS, workers=1, progress=None)
    assert remote.counts == local.counts
    assert {k: v[0] for k, v in remote.worst.items()} == {k: v[0] for k, v in local.worst.items()}
