"""`cogmech report` on runs of any policy: what the step log holds is reported, what it lacks is named.

A random-policy run logs no beliefs and no signal levels; in a sweep with the agent its
belief columns are null. The report then gives the mechanical objective E(U) (checked
here against the windows in the log), the actions, context and sensors, and says what it
left out.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w
from repo_paths import EXAMPLES, EXPERIMENTS

from cosim.cli import main
from cosim.policy.random_policy import RandomPolicy
from cosim.study import case_metrics
from cosim.study.report_markdown import markdown
from cosim.study.results import read_step_log

PRELEARNING = 7


def _beam(tmp_path: Path, beam_fmu: Path, source: Path, prelearning: int, active: int) -> Path:
    document = tomllib.loads(source.read_text())
    document["fmu"][0]["path"] = str(beam_fmu)
    document["schedule"].update(prelearning=prelearning, active=active)
    document["window"]["samples"] = 4
    path = tmp_path / source.name
    path.write_text(tomli_w.dumps(document))
    return path


def _per_seed_energy(log: pd.DataFrame) -> pd.Series:
    """E(U) = ||U||_F^2 / (N_l N_s) of every active window, averaged per seed: the report's objective."""
    active = log[log["phase"] == "active"]
    energy = active["window"].map(lambda w: float(np.mean(np.square(w))))
    return energy.groupby(active["seed"]).mean()


def test_report_on_a_random_policy_run_shows_what_the_log_holds_and_names_what_it_lacks(tmp_path, beam_fmu, capsys):
    experiment = _beam(tmp_path, beam_fmu, EXPERIMENTS / "pinball_beam_random.toml", prelearning=10, active=15)
    run_dir = tmp_path / "run"
    arguments = ["run", str(experiment), "--policy", "random", "--seeds", "0,1", "--no-progress", "--out", str(run_dir)]
    assert main(arguments) == 0
    assert main(["report", str(run_dir), "--final-steps", "5"]) == 0
    printed = capsys.readouterr().out
    report = json.loads((run_dir / "report" / "report.json").read_text())

    table = report["agents"]["random"]
    assert set(table) == {"E(U)", "E(U)_final"}  # no beliefs, no signal levels: no J_H, no J_E
    assert table["E(U)"]["mean"] == pytest.approx(_per_seed_energy(read_step_log(run_dir)).mean(), rel=1e-12)
    assert any("no belief_context" in line for line in report["skipped"])
    assert any("no obs_signal_norm" in line for line in report["skipped"])
    assert any("no reservoir_space.npz in the run of seed 0" in line for line in report["skipped"])
    assert {"trace_random", "temporal_objective", "violin_objective"} <= set(report["figures"])
    assert "perception_action" not in report["figures"]
    for figure in report["figures"].values():
        assert (run_dir / "report" / figure).stat().st_size > 1000
    assert "| random | 2 | " in printed and "Not in this report" in printed


class RandomPolicyWithReservoir(RandomPolicy):
    """The random policy with a reservoir space of its own: two points per pre-learning window's index."""

    def reservoir_space(self):
        steps = np.arange(PRELEARNING, dtype=float)
        points = np.stack([steps, steps**2], axis=-1)
        return {"points": np.stack([points + b for b in range(len(self.rngs))]), "centroids": -np.ones((2, 3, 2))}


def test_the_reservoir_figure_draws_what_the_run_stored_with_the_logs_contexts(tmp_path, beam_fmu, monkeypatch):
    from cosim.master.run import run_experiment
    from cosim.study import figures
    from cosim.study.report import build_report

    experiment = _beam(tmp_path, beam_fmu, EXPERIMENTS / "pinball_beam_random.toml", PRELEARNING, active=5)
    run_dir = run_experiment(
        experiment,
        [4, 6],
        out=tmp_path / "run",
        policy_factory=lambda name, spec, seeds: RandomPolicyWithReservoir(spec, seeds),
        store_windows=False,  # the figure does not need them
    )
    drawn = {}
    monkeypatch.setattr(figures, "reservoir_space", lambda path, *arguments: drawn.update(arguments=arguments) or path)
    report = json.loads((build_report(run_dir, tmp_path / "report", panel_seed=6) / "report.json").read_text())
    assert report["figures"]["reservoir_space"] == "reservoir_space_seed6.png"
    points, context, names, centroids, _ = drawn["arguments"]
    assert names == ["left_clamped", "doubly_clamped", "right_clamped"]
    steps = np.arange(PRELEARNING, dtype=float)
    np.testing.assert_array_equal(points, np.stack([steps, steps**2], axis=-1) + 1)  # seed 6 is batch row 1
    log = read_step_log(run_dir)
    pre = log[(log["seed"] == 6) & (log["phase"] == "prelearning")]
    np.testing.assert_array_equal(context, pre["context_index"])
    np.testing.assert_array_equal(centroids, -np.ones((3, 2)))


def test_trajectories_leave_out_what_an_agent_did_not_log_in_a_mixed_sweep():
    # a sweep's dataset: the agent's columns are null on the random policy's rows
    rows = []
    for agent in ("aif", "random"):
        for seed in (0, 1):
            for step in range(4):
                mine = agent == "aif"
                rows.append(
                    {
                        "agent": agent,
                        "seed": seed,
                        "step": step,
                        "phase": "active",
                        "context_index": step % 2,
                        "action_k_value": 1.0 + step,
                        "action_k": step,
                        "belief_context": [0.9, 0.1] if mine else None,
                        "obs_signal_norm": 2 if mine else None,
                        "signal_energy": 0.5 * (step + 1),
                        "a_entropy_signal_norm": 0.8 if mine else np.nan,
                    }
                )
    log = pd.DataFrame(rows)
    spec = case_metrics.MetricSpec("efficiency", effort=("k",))
    random = case_metrics.trajectories(log, "random", spec, 2, ["k"])
    assert random.cross_entropy is None and random.score is None and random.a_entropy == {}
    assert len(random.skipped) == 2
    # the objective (E(U) o_k)^-1 of the paper's Fig. 5e, from the logged E(U) and the effort
    np.testing.assert_allclose(random.objective[0], [1 / (0.5 * (s + 1) * (1.0 + s)) for s in range(4)])
    aif = case_metrics.trajectories(log, "aif", spec, 2, ["k"])
    assert aif.cross_entropy is not None and set(aif.a_entropy) == {"signal_norm"} and not aif.skipped
    scores = case_metrics.scores(random, final_steps=2)
    assert set(scores) == {"objective", "objective_final"}


def test_markdown_marks_metrics_an_agent_lacks_as_not_available():
    entry = {"mean": 1.0, "ci95": [0.5, 1.5], "n": 2}
    report = {
        "results": "sweep",
        "score": "J_E",
        "objective": "E(U)",
        "final_steps": 5,
        "agents": {"aif": {"J_E": entry, "J_H": entry, "E(U)": entry}, "random": {"E(U)": entry}},
        "seeds": {"aif": 2, "random": 2},
        "wall_seconds": {"aif": 1.0, "random": 1.0},
        "comparisons": {"random": {"objective": {"aif_over_other_minus_1": 0.0, "p": 1.0, "test": "paired t"}}},
        "figures": {},
        "skipped": ["random: no belief_context in its step log, so no contextual cross-entropy J_H"],
    }
    text = markdown(report)
    assert "| agent | seeds | J_E | J_H | E(U) | wall s |" in text
    assert "| random | 2 | n/a | n/a | 1.000 [0.500, 1.500] | 1 |" in text
    assert "| other | E(U) |" in text and "- random: no belief_context" in text


@pytest.mark.slow
def test_report_on_a_sweep_with_the_agent_and_the_random_policy(tmp_path, beam_fmu):
    from cosim.study.sweep import run_sweep
    from cosim.study.sweep_dataset import read_sweep

    experiment = _beam(tmp_path, beam_fmu, EXAMPLES / "pinball_beam.toml", prelearning=20, active=10)
    sweep_dir = tmp_path / "sweep"
    record = run_sweep(experiment, [0, 1], ["aif", "random"], sweep_dir, batch_size=2, workers=1, progress=False)
    assert not record.get("errors"), record.get("errors")
    assert main(["report", str(sweep_dir), "--final-steps", "5"]) == 0
    report = json.loads((sweep_dir / "report" / "report.json").read_text())
    assert {"J_E", "J_H", "E(U)"} <= set(report["agents"]["aif"])
    assert set(report["agents"]["random"]) == {"E(U)", "E(U)_final"}
    log = read_sweep(sweep_dir, columns=["agent", "seed", "phase", "signal_energy"])
    active = log[(log["phase"] == "active") & (log["agent"] == "random")]
    expected = active["signal_energy"].groupby(active["seed"]).mean().mean()
    assert report["agents"]["random"]["E(U)"]["mean"] == pytest.approx(expected, rel=1e-12)
    assert set(report["comparisons"]["random"]) == {"objective", "objective_final"}
    assert {"perception_action", "trace_random"} <= set(report["figures"])
    assert "reservoir_space" in report["figures"]  # from the run's stored reservoir space: a sweep keeps no windows


@pytest.mark.parametrize("panels", [2, 3, 6])
def test_observation_model_colour_bars_stay_clear_of_the_neighbouring_panels(monkeypatch, tmp_path, panels):
    from cosim.study import figures

    drawn = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: drawn.append(fig) or path)
    rng = np.random.default_rng(0)
    slices = {f"last snapshot (step 1000), slot {c}": rng.dirichlet(np.ones(6), 10).T for c in range(panels)}
    figures.observation_model(tmp_path / "a.png", slices, "mass_position", "o_E level - 1", "A(signal_norm)")
    (fig,) = drawn
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    bars = [a for a in fig.axes if hasattr(a, "_colorbar")]
    images = [a for a in fig.axes if a not in bars]
    assert len(bars) == len(images) == panels
    for i, (image, bar) in enumerate(zip(images, bars)):
        bar_box, image_box = bar.get_tightbbox(renderer), image.get_tightbbox(renderer)
        assert bar_box.x0 >= image.get_window_extent(renderer).x1  # beside its own panel
        if i + 1 < panels:  # its labels end before the next panel's tick labels and y label begin
            assert bar_box.x1 < images[i + 1].get_tightbbox(renderer).x0, f"colour bar {i} overlaps panel {i + 1}"
        assert image_box.x1 <= bar_box.x1
