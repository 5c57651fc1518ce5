"""The case studies end to end at small sizes: experiment files, sweep -> report, the demo.

Full-size runs are in docs/results.md; here the machinery is checked: the four example
files bind to the real FMUs, a short sweep of real agents reports scores that equal
the paper's formulas applied by hand to the step log, and the demo command runs.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w
from repo_paths import EXAMPLES

from cosim.experiment.bindings import bind
from cosim.experiment.loader import load_experiment, parse_experiment
from cosim.experiment.schema import ExperimentError
from cosim.study import case_metrics
from cosim.study.report import build_report
from cosim.study.sweep import run_sweep
from cosim.study.sweep_dataset import read_sweep

CASES = ["pinball_beam.toml", "pinball_beam_reserve_bmr.toml", "pinball_beam_strain.toml", "portal_frame.toml"]


def _shortened(tmp_path: Path, name: str, fmu: Path, prelearning: int, active: int, **schedule) -> Path:
    document = tomllib.loads((EXAMPLES / name).read_text())
    document["fmu"][0]["path"] = str(fmu)
    document["schedule"].update(prelearning=prelearning, active=active, **schedule)
    document["results"]["snapshot_every"] = 10
    path = tmp_path / name
    path.write_text(tomli_w.dumps(document))
    return path


@pytest.mark.parametrize("name", CASES)
def test_example_files_bind_to_the_project_fmus_and_differ_only_in_data(name, beam_fmu, frame_fmu):
    experiment, _ = load_experiment(EXAMPLES / name)
    bindings = bind(experiment, EXAMPLES / name)  # every variable name exists in the FMU
    settings = experiment.policy_settings()
    from agent.settings import parse_settings

    parse_settings(settings, tuple(len(a.levels) for a in bindings.actions))  # the agent accepts them
    assert experiment.schedule.prelearning == 1000  # the paper's common pre-learning length


def test_metric_spec_reads_the_metric_section_and_names_bad_keys():
    def experiment(metric: dict):
        document = tomllib.loads((EXAMPLES / "portal_frame.toml").read_text())
        return parse_experiment({**document, "metric": metric}, "portal_frame.toml")

    spec = case_metrics.MetricSpec.from_experiment(experiment({"kind": "efficiency"}))
    # the paper's eta bounds (Supplementary B) and every action factor as effort by default
    assert spec.effort == ("k_c", "k_b") and spec.bounds == (0.07, 0.625) and spec.score_name == "J_eta"
    assert case_metrics.MetricSpec.from_experiment(experiment({})).effort == ()
    with pytest.raises(ExperimentError, match="metric.kind"):
        experiment({"kind": "speed"})
    with pytest.raises(ExperimentError, match="metric.effort"):
        experiment({"kind": "efficiency", "effort": ["k_x"]})
    with pytest.raises(ExperimentError, match="metric.bounds"):
        experiment({"kind": "efficiency", "bounds": [0.6, 0.1]})


def test_strategies_pick_the_most_frequent_values_per_context():
    run = case_metrics.AgentTrajectories(
        agent="aif",
        seeds=np.array([0]),
        context=np.array([[0, 0, 1, 1, 0, 1, 1, 1]]),
        context_beliefs=np.zeros((1, 8, 2)),
        signal_level=np.ones((1, 8)),
        score=np.ones((1, 8)),
        cross_entropy=np.zeros((1, 8)),
        actions={},
        action_values={
            "k_c": np.array([[0.8, 0.8, 1.2, 1.2, 0.8, 1.2, 1.1, 1.2]]),
            "k_b": np.array([[1.2, 1.2, 0.8, 0.8, 1.1, 0.8, 0.8, 0.8]]),
        },
        a_entropy={},
    )
    out = case_metrics.strategies(run, ["L", "D"], last_fraction=0.5)  # steps 4..7
    assert out["L"]["most_frequent"] == {"k_c": 0.8, "k_b": 1.1} and out["L"]["steps"] == 1
    assert out["D"]["most_frequent"] == {"k_c": 1.2, "k_b": 0.8}
    assert out["D"]["most_frequent_share"] == pytest.approx(2 / 3)
    assert out["D"]["mean"]["k_c"] == pytest.approx((1.2 + 1.1 + 1.2) / 3)


def test_cluster_purity_counts_windows_in_their_clusters_majority_context():
    run = case_metrics.AgentTrajectories(
        agent="aif",
        seeds=np.array([0, 1]),
        context=np.array([[0, 0, 1, 1, 2, 2], [0, 1, 2, 0, 1, 2]]),
        context_beliefs=np.zeros((2, 6, 3)),
        signal_level=np.ones((2, 6)),
        score=np.ones((2, 6)),
        cross_entropy=np.zeros((2, 6)),
        actions={},
        action_values={},
        a_entropy={},
        cluster=np.array([[0, 0, 1, 1, 2, 2], [0, 0, 0, 0, 1, 1]]),
    )
    # seed 0: a perfect partition; seed 1: cluster 0 holds contexts 0,1,2,0 (2 of 4), cluster 1 holds 1,2 (1 of 2)
    np.testing.assert_allclose(case_metrics.cluster_purity(run), [1.0, 3 / 6])


def test_confidence_interval_is_the_t_interval():
    values = np.array([1.0, 2.0, 3.0, 4.0])
    mean, lo, hi = case_metrics.confidence_interval(values)
    half = 3.182446305284263 * values.std(ddof=1) / 2  # t(0.975, 3) from tables
    assert mean == 2.5 and lo == pytest.approx(2.5 - half) and hi == pytest.approx(2.5 + half)


@pytest.mark.slow
def test_frame_sweep_report_scores_equal_the_papers_formulas_on_the_log(tmp_path, frame_fmu):
    experiment = _shortened(tmp_path, "portal_frame.toml", frame_fmu, prelearning=30, active=20)
    sweep_dir = tmp_path / "sweep"
    record = run_sweep(
        experiment, [0, 1], ["aif", "random_learning"], sweep_dir, batch_size=2, workers=2, progress=False
    )
    assert not record.get("errors"), record.get("errors")
    out = build_report(sweep_dir, tmp_path / "report", final_steps=5)
    report = json.loads((out / "report.json").read_text())

    log = read_sweep(sweep_dir)
    active = log[log["phase"] == "active"]
    for agent in ("aif", "random_learning"):
        rows = active[active["agent"] == agent]
        # eta_t = ((o_E (k_c + k_b))^-1 - 0.07) / (0.625 - 0.07), Supplementary B
        eta = (1 / (rows["obs_signal_norm"] * (rows["action_k_c_value"] + rows["action_k_b_value"])) - 0.07) / 0.555
        per_seed = eta.groupby(rows["seed"]).mean()
        assert report["agents"][agent]["J_eta"]["mean"] == pytest.approx(per_seed.mean(), rel=1e-9)
        assert report["agents"][agent]["J_eta"]["n"] == 2
        assert 0 <= report["agents"][agent]["J_H"]["mean"] <= -math.log(1e-12)
    assert set(report["strategies"]["aif"]) <= {"L", "D", "R"}
    for figure in report["figures"].values():
        assert (out / figure).stat().st_size > 1000


@pytest.mark.slow
def test_beam_run_with_model_reduction_reports_before_and_after(tmp_path, beam_fmu):
    from cosim.master.run import run_experiment
    from cosim.study.results import read_snapshots, read_step_log

    experiment = _shortened(
        tmp_path,
        "pinball_beam_reserve_bmr.toml",
        beam_fmu,
        prelearning=40,
        active=20,
        model_reduction={"step": 10, "factor": "mass_position", "remove": 4},
    )
    run_dir = run_experiment(experiment, [3], out=tmp_path / "run")
    log = read_step_log(run_dir)
    active = log[log["phase"] == "active"]
    # after the reduction the agent only ever chooses among the 6 positions it kept
    after = active[active["step"] >= 40 + 10]["action_mass_position"]
    snapshots = read_snapshots(run_dir)
    retained = snapshots[max(snapshots)]["retained_mass_position"][0]
    assert len(retained) == 6 and set(after.unique()) <= set(retained.tolist())
    out = build_report(run_dir, tmp_path / "report", final_steps=5)
    report = json.loads((out / "report.json").read_text())
    # J_E is the time mean of the signal-norm levels (Supplementary B)
    assert report["agents"]["aif"]["J_E"]["mean"] == pytest.approx(active["obs_signal_norm"].mean())
    assert "perception_action" in report["figures"] and "observation_model_reduction" in report["figures"]
    # the model just before the reduction has every position; after it, the removed ones are NaN
    final = snapshots[max(snapshots)]
    before, after = final["A_signal_norm_before_reduction"][0], final["A_signal_norm"][0]
    removed = sorted(set(range(10)) - set(retained.tolist()))
    assert not np.isnan(before).any()
    assert np.isnan(after[:, removed]).all() and not np.isnan(after[:, retained]).any()


@pytest.mark.slow
def test_demo_runs_the_beam_case_and_says_where_the_results_are(tmp_path, beam_fmu, capsys):
    from cosim.cli import main

    experiment = _shortened(tmp_path, "pinball_beam.toml", beam_fmu, prelearning=30, active=20)
    code = main(
        ["demo", "--fmu-dir", str(beam_fmu.parent), "--experiment", str(experiment), "--out", str(tmp_path / "demo")]
    )
    printed = capsys.readouterr().out
    assert code == 0
    assert "pinball_beam.fmu: 1260 DOFs" in printed and "passed" in printed
    figure = tmp_path / "demo" / "report" / "perception_action_aif_seed0.png"
    assert figure.exists() and str(figure) in printed
    summary = pd.read_json(tmp_path / "demo" / "run" / "summary.json", typ="series")
    assert summary["status"] == "complete" and summary["steps"] == 50


def test_the_demos_defaults_are_the_repositorys_example_and_fmu_folder():
    from cosim.cli import demo

    assert demo.DEFAULT_EXPERIMENT == EXAMPLES / "pinball_beam.toml" and demo.DEFAULT_EXPERIMENT.exists()
    assert EXAMPLES.parent == demo.REPO and (demo.REPO / "fmu_build").is_dir()
