"""Reports that read correctly at small n: the final phase's real length, intervals and bands
inside what the metric can take, strip plots for few seeds, colour bars, integer ticks,
legends, the smoothing window, the FMU's units, level values, simulation time."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest
import tomli_w
from matplotlib.collections import PathCollection, PolyCollection
from repo_paths import EXPERIMENTS

from cosim.cli import main
from cosim.study import case_metrics, figures
from cosim.study.report_markdown import markdown


@pytest.fixture
def drawn(monkeypatch):
    """The figures the code under test draws, kept open instead of saved."""
    kept: list = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: kept.append(fig) or path)
    return kept


def entry(mean, lo, hi, n=2):
    return {"mean": mean, "ci95": [lo, hi], "n": n}


def test_tables_state_the_real_length_of_a_final_phase_shorter_than_asked():
    report = {
        "results": "run",
        "score": "J_E",
        "objective": "E(U)",
        "final_steps": 100,
        "final_span": {"aif": 50, "utility_learning": 50},
        "agents": {a: {"J_E": entry(3, 2, 4), "J_E_final": entry(3, 2, 4)} for a in ("aif", "utility_learning")},
        "seeds": {"aif": 2, "utility_learning": 2},
        "wall_seconds": {"aif": 1.0, "utility_learning": 1.0},
        "comparisons": {
            "utility_learning": {"score_final": {"aif_over_other_minus_1": 0.1, "p": 0.5, "test": "paired t"}}
        },
        "figures": {},
    }
    text = markdown(report)
    assert "| agent | seeds | J_E | J_E_final (last 50) | wall s |" in text
    assert "| other | J_E_final (last 50) |" in text
    assert "the whole active phase, which has 50 < 100" in text


def test_the_final_span_is_the_active_phase_when_it_is_shorter():
    run = case_metrics.AgentTrajectories(
        "aif", np.arange(2), np.zeros((2, 50), int), None, None, np.ones((2, 50)), None, {}, {}, {}
    )
    assert case_metrics.final_span(run, 100) == 50 and case_metrics.final_span(run, 20) == 20


def test_a_two_seed_interval_is_cut_to_the_levels_the_score_can_take():
    spec = case_metrics.MetricSpec("performance", signal_levels=6)
    assert spec.limits("score") == (1.0, 6.0) and spec.limits("objective") == (0.0, np.inf)
    # mean 3.45, sem 2.45: t(0.975, 1) = 12.706 gives [-27.7, 34.6] uncut
    mean, lo, hi = case_metrics.confidence_interval(np.array([1.0, 5.9]), limits=spec.limits("score"))
    assert (mean, lo, hi) == (pytest.approx(3.45), 1.0, 6.0)
    uncut = case_metrics.confidence_interval(np.array([1.0, 5.9]))
    assert uncut[1] == pytest.approx(3.45 - 12.7062 * 2.45, rel=1e-4)


def test_the_efficiency_limits_follow_the_levels_and_the_effort_factors():
    experiment = tomllib.loads((EXPERIMENTS / "portal_frame_random.toml").read_text())
    experiment["metric"] = {"kind": "efficiency", "effort": ["k_c", "k_b"]}
    from cosim.experiment.loader import parse_experiment

    spec = case_metrics.MetricSpec.from_experiment(parse_experiment(experiment, "frame.toml"))
    levels = {a["name"]: a["levels"] for a in experiment["action"]}
    least = sum(min(levels[n]) for n in spec.effort)
    most = sum(max(levels[n]) for n in spec.effort)
    eta_min, eta_max = spec.bounds
    assert spec.limits("score") == pytest.approx(
        ((1 / (6 * most) - eta_min) / (eta_max - eta_min), (1 / least - eta_min) / (eta_max - eta_min))
    )


def test_bands_stay_within_what_the_metric_can_take(drawn, tmp_path):
    values = np.array([[1.0] * 20, [6.0] * 20])  # 2 seeds at the two ends of J_E's levels
    mean, low, high = figures.band(values, (1.0, 6.0))
    assert low.min() >= 1.0 and high.max() <= 6.0 and np.allclose(mean, 3.5)
    figures.temporal(tmp_path / "t.png", {"aif": values}, "o_E", "o_E", (1.0, 6.0))
    (ax,) = drawn[0].axes
    (band_polygon,) = [c for c in ax.collections if isinstance(c, PolyCollection)]
    y = np.concatenate([path.vertices[:, 1] for path in band_polygon.get_paths()])
    assert y.min() >= 1.0 and y.max() <= 6.0
    assert 0.8 < ax.get_ylim()[0] < 1.0  # the axis does not reach far below the lowest level
    assert "6-step moving average" in ax.get_title()  # the smoothing window, stated
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["AIF (n = 2)"]


@pytest.mark.parametrize(("seeds", "violin"), [(2, False), (4, False), (5, True)])
def test_few_seeds_are_drawn_as_points_not_as_a_violin(drawn, tmp_path, seeds, violin):
    values = np.linspace(2.0, 4.0, seeds)
    figures.violins(tmp_path / "v.png", {"aif": values, "random": values - 1}, "J_E")
    (ax,) = drawn[0].axes
    bodies = [c for c in ax.collections if isinstance(c, PolyCollection)]
    points = [c for c in ax.collections if isinstance(c, PathCollection)]
    assert bool(bodies) == violin and bool(points) != violin
    if not violin:
        np.testing.assert_allclose(np.sort(points[0].get_offsets()[:, 1]), values)
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["a seed", "mean"]
    assert ax.get_xticklabels()[0].get_text().endswith(f"n = {seeds}")


def test_the_perception_action_figure_has_colour_bars_integer_slots_and_a_legend(drawn, tmp_path):
    T, levels = 30, [0.05, 0.15, 0.25]
    rng = np.random.default_rng(1)
    figures.perception_action(
        tmp_path / "pa.png",
        context=rng.integers(0, 3, T),
        context_names=["a", "b", "c"],
        context_beliefs=rng.dirichlet(np.ones(3), T),
        signal_level=rng.integers(1, 7, T),
        action_posteriors={"mass_position": rng.dirichlet(np.ones(3), T)},
        actions={"mass_position": rng.integers(0, 3, T)},
        action_levels={"mass_position": levels},
        time_axis=figures.TimeAxis(first_end=101.0, window=1.0),
    )
    action, level, slots, context = drawn[0].axes
    # the action posterior's and the context beliefs' images, each with its colour bar of 0..1
    bars = [image.colorbar for ax in (action, slots) for image in ax.images]
    assert len(bars) == 2 and all(bar is not None and bar.mappable.get_clim() == (0, 1) for bar in bars)
    assert list(slots.get_yticks()) == [0, 1, 2] and slots.get_ylabel() == "q(context slot)"
    assert [t.get_text() for t in action.get_legend().get_texts()] == ["chosen action"]
    assert list(level.get_yticks()) == [1, 2, 3, 4, 5, 6]
    assert context.get_xlabel() == "simulation time (s)"
    chosen = next(c for c in action.collections if isinstance(c, PathCollection))
    np.testing.assert_allclose(chosen.get_offsets()[:, 0], 101.0 + np.arange(T))


def test_the_observation_model_is_labelled_with_the_action_values(drawn, tmp_path):
    levels = [0.05, 0.15, 0.25, 0.35]
    figures.observation_model(
        tmp_path / "A.png",
        {"slot 0": np.full((6, 4), 1 / 6)},
        "mass_position",
        "o_E level",
        "",
        levels,
        [1, 2, 3, 4, 5, 6],
    )
    ax = drawn[0].axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.05", "0.15", "0.25", "0.35"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["1", "2", "3", "4", "5", "6"]


def test_a_report_names_the_fmus_units_and_draws_in_simulation_time(tmp_path, beam_fmu, drawn):
    document = tomllib.loads((EXPERIMENTS / "pinball_beam_random.toml").read_text())
    document["fmu"][0]["path"] = str(beam_fmu)
    document["schedule"].update(prelearning=10, active=15)
    document["window"]["samples"] = 4
    path = tmp_path / "beam.toml"
    path.write_text(tomli_w.dumps(document))
    run_dir = tmp_path / "run"
    assert main(["run", str(path), "--policy", "random", "--seeds", "0,1", "--no-progress", "--out", str(run_dir)]) == 0
    summary = json.loads((run_dir / "summary.json").read_text())
    assert {s["unit"] for s in summary["sensors"]} == {"m"}  # the beam's displacements (fmu_build/variables.py)
    assert main(["report", str(run_dir), "--time"]) == 0
    report = json.loads((run_dir / "report" / "report.json").read_text())
    assert report["final_span"] == {"random": 15} and set(report["sensor_units"].values()) == {"m"}
    labels = [ax.get_ylabel() for fig in drawn for ax in fig.axes]
    assert "E(U) (m^2)" in labels and not any("sensor units" in label for label in labels)
    temporal = next(fig for fig in drawn if fig.axes[0].get_ylabel() == "E(U) (m^2)").axes[0]
    assert temporal.get_xlabel() == "simulation time (s)"
    window = 4 * tomllib.loads((run_dir / "experiment.toml").read_text())["window"]["step"]
    x = temporal.get_lines()[0].get_xdata()
    np.testing.assert_allclose(x, (10 + 1 + np.arange(15)) * window)
    text = (run_dir / "report" / "report.md").read_text()
    assert "E(U)_final (last 15)" in text and "the whole active phase, which has 15 < 100" in text
