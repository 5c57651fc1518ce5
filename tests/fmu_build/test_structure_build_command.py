"""`cogmech build STRUCTURE.toml --out DIR` writes the structure's ROM and its validation report."""

from __future__ import annotations

import json

import numpy as np
import pytest
from structure_models import box_deck, require_ccx

from cosim.cli import main
from fmu_build.structure_rom import StructureStaticROM

STRUCTURE = """
[model]
source = "calculix"
file = "bar.inp"

[[support]]
name = "clamped"
node_sets = ["FIXED"]

[[load]]
name = "pull"
node_set = "TIP"
amplitude = 1000.0
direction = [1, 0, 0]

[[output]]
name = "tip_ux"
quantity = "displacement"
node_set = "TIP"
direction = [1, 0, 0]
"""


@pytest.mark.slow
def test_a_structure_file_builds_its_rom_and_report(tmp_path, capsys):
    require_ccx()
    E, area, length, force = 70e9, 0.04 * 0.04, 1.0, 1000.0
    box_deck(tmp_path / "bar.inp", size=(length, 0.04, 0.04), cells=(8, 1, 1), material=(E, 0.0, 2700.0))
    (tmp_path / "bar.toml").write_text(STRUCTURE)
    status = main(["build", str(tmp_path / "bar.toml"), "--out", str(tmp_path / "out")])
    printed = capsys.readouterr().out
    assert status == 0, printed
    report = json.loads((tmp_path / "out" / "bar.validation.json").read_text())
    rom = StructureStaticROM.load(tmp_path / "out" / "bar.rom.npz")
    assert report["passed"] and report["n_modes"] == rom.n_modes
    assert report["model"]["dofs"] == 3 * 9 * 4 and report["free_dofs"] == {"clamped": 3 * 8 * 4}
    # a bar of nu = 0 pulled at its end stretches by F L / (E A), exactly for linear bricks
    tip = rom.response(0, rom.right_hand_sides(0, [force], 0.0, 0.0)[:, :1])[0, 0]
    assert np.isclose(tip, force * length / (E * area), rtol=1e-3)
    assert "validation: passed" in printed and "next milestone" in printed


def test_a_name_that_is_neither_a_bundled_structure_nor_a_file_is_one_line(tmp_path, capsys):
    assert main(["build", "bridge", "--out", str(tmp_path / "out")]) == 2
    message = capsys.readouterr().err.strip()
    assert message.splitlines() == [message] and "'bridge'" in message and "beam" in message
    assert not (tmp_path / "out").exists()
