"""A script that runs an experiment needs no ``if __name__ == "__main__":``: the worker
processes of a foreign FMU do not import the script again."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from experiment_files import inflow_tank_experiment
from repo_paths import REPO

# a script as a new user writes it: no guard, run at import
SCRIPT = """
import json, sys
from cosim.master.run import run_experiment
from cosim.study.results import read_summary

run_dir = run_experiment(sys.argv[1], [0, 1], out=sys.argv[2])
summary = read_summary(run_dir)
workers = summary["fmu_in_worker_processes"]
print(json.dumps({{"status": summary["status"], "rows": summary["rows"], "workers": workers}}))
"""


def test_a_script_without_a_main_guard_runs_a_foreign_fmu_in_worker_processes(tmp_path, drain_tank_fmu):
    experiment = inflow_tank_experiment(tmp_path, drain_tank_fmu, prelearning=5, active=5)
    script = tmp_path / "script.py"
    script.write_text(SCRIPT.format())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, str(script), str(experiment), str(tmp_path / "run")],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "RunDirectoryBusy" not in done.stderr and "Traceback" not in done.stderr
    outcome = json.loads(done.stdout.strip().splitlines()[-1])
    assert outcome == {"status": "complete", "rows": 2 * (5 + 5), "workers": True}
    assert {"experiment.toml", "steps", "summary.json"} <= {p.name for p in Path(tmp_path / "run").iterdir()}
