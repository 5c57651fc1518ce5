"""A run whose agent re-clusters: the beam with a support withheld from pre-learning.

``[context] available_from`` keeps the right-clamped beam out of pre-learning; with
``[agent.novelty]`` on the agent meets it as a regime it never saw and adds a cluster. The
run logs the novelty columns (a run with novelty off has none), resumes value for value,
and is refused by ``cogmech export-controller`` in one line.
"""

from __future__ import annotations

import signal
import tomllib

import pytest
import tomli_w
from repo_paths import EXAMPLES
from test_resume import resumed_equals_uninterrupted

from cosim.cli import main
from cosim.master.run import run_experiment
from cosim.study.results import read_step_log

NOVELTY_COLUMNS = ("novelty_statistic", "novelty_triggered", "n_clusters")


def withheld_beam(tmp_path, beam_fmu, novelty: bool, active: int = 200, prelearning: int = 150):
    """The beam example, short, its right-clamped support available from the first active interaction."""
    document = tomllib.loads((EXAMPLES / "pinball_beam.toml").read_text())
    document["fmu"][0]["path"] = str(beam_fmu)
    document["schedule"].update(prelearning=prelearning, active=active)
    document["context"]["available_from"] = {"right_clamped": prelearning}
    document["encoder"] = {"reservoir_size": 60}
    if novelty:
        document["agent"]["novelty"] = {"enabled": True, "max_clusters": 5}
    document["results"] = {"flush_seconds": 0.05, "snapshot_every": 0}
    path = tmp_path / f"beam_novelty_{novelty}.toml"
    path.write_text(tomli_w.dumps(document))
    return path


def test_a_run_without_novelty_has_no_novelty_columns(tmp_path, beam_fmu):
    log = read_step_log(run_experiment(withheld_beam(tmp_path, beam_fmu, False, active=20), [0], out=tmp_path / "off"))
    assert not set(NOVELTY_COLUMNS) & set(log.columns)
    assert set(log[log["phase"] == "prelearning"]["context"]) == {"left_clamped", "doubly_clamped"}


@pytest.mark.slow
def test_the_withheld_support_triggers_a_new_cluster_and_export_is_refused(tmp_path, beam_fmu, capsys):
    run_dir = run_experiment(withheld_beam(tmp_path, beam_fmu, True), [0, 1], out=tmp_path / "on")
    log = read_step_log(run_dir)
    active = log[log["phase"] == "active"]
    assert set(NOVELTY_COLUMNS) <= set(log.columns)
    for seed, rows in active.groupby("seed"):
        right = rows[rows["context"] == "right_clamped"]
        assert len(right) > 0, f"seed {seed}: the chain never entered right_clamped"
        assert rows["n_clusters"].iloc[-1] > 3, f"seed {seed} did not re-cluster"
        first = rows[rows["novelty_triggered"]]["step"].min()
        assert first >= right["step"].min(), f"seed {seed} triggered before the new support appeared"
    assert main(["export-controller", str(run_dir), "--seed", "0", "--out", str(tmp_path / "c.fmu")]) == 2
    error = capsys.readouterr().err.strip()
    assert "re-clusters online (agent.novelty.enabled)" in error and len(error.splitlines()) == 1


@pytest.mark.slow
def test_a_reclustering_run_resumes_value_for_value(tmp_path, beam_fmu):
    path = withheld_beam(tmp_path, beam_fmu, True, active=1200)
    log = resumed_equals_uninterrupted(tmp_path, path, "0,1", signal.SIGTERM, parts=8)
    assert log["novelty_triggered"].any() and log["n_clusters"].max() > 3
