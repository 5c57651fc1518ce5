"""docs/python.md's examples run as written, in order, and what they show holds: the
noise-free samples follow the drain tank's exact solution, the noisy ones are those of the log."""

from __future__ import annotations

import importlib.util
import re
import shutil

import numpy as np
import pytest
from foreign.tank_reference import level_after
from repo_paths import REPO

DOC = REPO / "docs" / "python.md"
BLOCK = re.compile(r"```python\n(.*?)```", re.DOTALL)


def doc_blocks() -> list[str]:
    return BLOCK.findall(DOC.read_text())


@pytest.fixture
def doc_namespace(tmp_path, monkeypatch, drain_tank_fmu):
    """Every block of docs/python.md run in one namespace, in a directory laid out as the repository's."""
    examples = tmp_path / "examples" / "foreign"
    examples.mkdir(parents=True)
    shutil.copy(REPO / "examples" / "foreign" / "drain_tank.toml", examples)
    shutil.copy(drain_tank_fmu, examples / "drain_tank.fmu")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for block in doc_blocks():
        needs = re.match(r"# needs: (\w+)", block)
        if needs and importlib.util.find_spec(needs[1]) is None:
            continue  # an optional reader this environment lacks
        exec(compile(block, f"{DOC}", "exec"), namespace)
    return namespace


def test_the_python_page_has_examples_of_every_part():
    text = "\n".join(doc_blocks())
    for call in ("cosim.load(", "model_copy(", "cosim.run(", "RunFailed", "check=False", ".step_log()", ".arrow()"):
        assert call in text
    assert ".samples(0)" in text and "noisy=True" in text and "duckdb" in text


def test_the_python_page_runs_and_its_samples_follow_the_tank(doc_namespace):
    result, clean, noisy = doc_namespace["result"], doc_namespace["clean"], doc_namespace["noisy"]
    assert result.ok and result.status == "complete" and result.seeds == [0, 1]
    assert result.units == {"level": "m", "outflow": "m3/s"}  # tests/foreign/drain_tank.xml
    log = result.step_log()
    rows = log[log["seed"] == 0]
    assert clean.dtype.names == ("time", "level", "outflow") and len(clean) == 50 * 10
    np.testing.assert_allclose(clean["time"], 0.05 * np.arange(1, 501), rtol=1e-12)
    # the level sample by sample from the tank's equations, with the log's inputs per window
    inflow = {"dry": 0.02, "normal": 0.1, "flood": 0.3}  # examples/foreign/drain_tank.toml
    level, expected = 0.3, []
    for row in rows.itertuples():
        for _ in range(10):
            level = level_after(level, inflow[row.context], bool(row.action_pump_value), row.action_valve, 0.05)
            expected.append(level)
    np.testing.assert_allclose(clean["level"], expected, rtol=1e-9, atol=1e-12)
    windows = np.stack(rows["window"].to_numpy()).reshape(-1, 2)
    np.testing.assert_array_equal(noisy["level"], windows[:, 0])
    assert not np.array_equal(noisy["level"], clean["level"])
    relative = np.abs(noisy["level"] - clean["level"]) / np.abs(clean["level"])
    assert np.median(relative) < 0.1  # 5 % noise of the window's RMS


def test_the_python_page_shows_a_failed_run_raising_with_its_reason(doc_namespace):
    kept = doc_namespace["kept"]
    assert not kept.ok and kept.status == "failed"
    with pytest.raises(doc_namespace["cosim"].RunFailed, match="seed 0 failed at step 4: FMUCallError"):
        kept.raise_for_status()
    assert kept.failures[0]["call"] == "fmi2DoStep" and kept.failures[0]["time"] == pytest.approx(2.0)
