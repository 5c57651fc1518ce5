"""A structure file that cannot be built is one line naming file and key, exit 2, and nothing in --out."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.io
from structure_models import (
    CLAMPED,
    TIP_DISPLACEMENT,
    box_deck,
    box_geo,
    build_fails,
    calculix_model,
    gmsh_model,
    require_ccx,
)

SUPPORT, OUTPUT = CLAMPED, TIP_DISPLACEMENT
MODEL = calculix_model("box.inp")
GMSH_MODEL = gmsh_model("box.geo")


@pytest.fixture
def deck(tmp_path):
    require_ccx()
    return box_deck(tmp_path / "box.inp", cells=(4, 1, 1))


def test_an_unknown_key_is_named(tmp_path, capsys, deck):
    build_fails(tmp_path, capsys, MODEL + SUPPORT.replace("node_sets", "nodesets") + OUTPUT, "support[0].nodesets")


def test_more_modes_than_the_model_has_are_refused_not_capped(tmp_path, capsys, deck):
    # 4 x 1 x 1 hexahedra: 20 nodes, 60 DOFs, 12 of them clamped
    text = MODEL + SUPPORT + OUTPUT + "[rom]\nmodes = 100000\n"
    build_fails(tmp_path, capsys, text, "rom.modes", "100000", "48 free DOFs", "at most 47")


def test_a_key_of_another_source_is_named(tmp_path, capsys, deck):
    build_fails(tmp_path, capsys, MODEL + "degree = 2\n" + SUPPORT + OUTPUT, "model", "degree")


def test_a_node_set_that_the_deck_lacks_is_named(tmp_path, capsys, deck):
    text = MODEL + SUPPORT.replace('"FIXED"', '"NOPE"') + OUTPUT
    build_fails(tmp_path, capsys, text, "support[0].node_sets", "'NOPE'", "FIXED")


def test_an_element_set_that_the_deck_lacks_is_named(tmp_path, capsys, deck):
    stiffness = '[[stiffness]]\nname = "k_web"\ngroups = ["WEB"]\n'
    build_fails(tmp_path, capsys, MODEL + SUPPORT + stiffness + OUTPUT, "stiffness[0].groups", "'WEB'")


def test_an_unsupported_element_type_is_named_with_its_line(tmp_path, capsys):
    (tmp_path / "box.inp").write_text("*NODE\n1, 0, 0, 0\n2, 1, 0, 0\n*ELEMENT, TYPE=B31, ELSET=E\n1, 1, 2\n")
    message = build_fails(tmp_path, capsys, MODEL + SUPPORT + OUTPUT, "box.inp:4", "B31")
    assert "C3D8" in message  # what is supported


def test_an_unsupported_keyword_is_named_with_its_line(tmp_path, capsys):
    deck = box_deck(tmp_path / "box.inp", cells=(4, 1, 1), extra="*EQUATION\n2\n1, 1, 1., 2, 1, -1.")
    line = deck.read_text().splitlines().index("*EQUATION") + 1
    build_fails(tmp_path, capsys, MODEL + SUPPORT + OUTPUT, f"box.inp:{line}", "*EQUATION")


def test_a_support_that_leaves_rigid_body_modes_is_refused(tmp_path, capsys, deck):
    # the fixed face held along z only: it may still slide in x and y and turn about z
    text = MODEL + SUPPORT + "directions = [3]\n" + OUTPUT
    build_fails(tmp_path, capsys, text, "support[0]", "'clamped'", "rigid-body")


def test_a_mass_position_outside_the_model_is_refused(tmp_path, capsys, deck):
    mass = "[mass]\nmass = 1.0\npositions = [[0.5, 0.0, 0.01], [2.0, 0.0, 0.0]]\n"
    build_fails(tmp_path, capsys, MODEL + SUPPORT + mass + OUTPUT, "mass.positions[1]", "not a node")


def test_a_mass_position_set_that_does_not_exist_is_named(tmp_path, capsys, deck):
    mass = '[mass]\nmass = 1.0\npositions = ["TIP", "MIDDLE"]\n'
    build_fails(tmp_path, capsys, MODEL + SUPPORT + mass + OUTPUT, "mass.positions[1]", "'MIDDLE'")


def test_a_missing_ccx_says_how_to_install_it(tmp_path, capsys, monkeypatch):
    box_deck(tmp_path / "box.inp", cells=(4, 1, 1))
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    build_fails(tmp_path, capsys, MODEL + SUPPORT + OUTPUT, "model.source", "apt-get install calculix-ccx")


def test_a_missing_model_file_is_named(tmp_path, capsys):
    build_fails(tmp_path, capsys, MODEL + SUPPORT + OUTPUT, "model.file", "box.inp")


def test_the_error_is_one_line_without_a_traceback_from_the_command(tmp_path):
    structure = tmp_path / "bad.toml"
    structure.write_text(MODEL + SUPPORT + OUTPUT + "[rom]\nmodes = 0\n")
    result = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "build", str(structure), "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert "rom.modes" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


def test_a_node_set_of_nodes_no_element_uses_is_refused(tmp_path, capsys):
    require_ccx()
    box_deck(tmp_path / "box.inp", cells=(4, 1, 1), extra="*NODE, NSET=LONE\n9999, 5.0, 5.0, 5.0")
    load = '[[load]]\nname = "push"\nnode_set = "LONE"\namplitude = 1.0\ndirection = [0, 0, 1]\n'
    build_fails(tmp_path, capsys, MODEL + SUPPORT + load + OUTPUT, "load[0].node_set", "'LONE'", "no node")


def write_matrices(tmp_path, stiffness: np.ndarray, rows: int) -> str:
    scipy.io.mmwrite(tmp_path / "K.mtx", stiffness)
    scipy.io.mmwrite(tmp_path / "M.mtx", np.eye(len(stiffness)))
    lines = ["node,direction,x,y,z"] + [f"{1 + j // 3},{1 + j % 3},{j // 3},0,0" for j in range(rows)]
    (tmp_path / "dofs.csv").write_text("\n".join(lines) + "\n")
    return '[model]\nsource = "matrices"\nstiffness = "K.mtx"\nmass = "M.mtx"\ndof_map = "dofs.csv"\n'


def test_a_stiffness_matrix_that_is_not_symmetric_is_named(tmp_path, capsys):
    stiffness = np.eye(6)
    stiffness[0, 1] = 0.5
    model = write_matrices(tmp_path, stiffness, 6)
    build_fails(tmp_path, capsys, model + SUPPORT + OUTPUT, "model.stiffness", "not symmetric")


def test_a_dof_map_without_a_row_per_dof_is_named(tmp_path, capsys):
    model = write_matrices(tmp_path, np.eye(6), 5)
    build_fails(tmp_path, capsys, model + SUPPORT + OUTPUT, "model.dof_map", "5 rows for a 6-DOF model")


def test_a_gmsh_model_without_a_physical_volume_is_named(tmp_path, capsys):
    # the cells of the model are those of its physical volumes: here the surfaces' groups only
    geo = box_geo(tmp_path / "box.geo", cells=(4, 1, 1))
    lines = [line for line in geo.read_text().splitlines() if not line.startswith("Physical Volume")]
    geo.write_text("\n".join(lines) + "\n")
    build_fails(tmp_path, capsys, GMSH_MODEL + SUPPORT + OUTPUT, "model.file", "box.geo has no physical volume group")


def test_a_gmsh_cell_in_two_physical_volumes_is_named(tmp_path, capsys):
    geo = box_geo(tmp_path / "box.geo", cells=(4, 1, 1))
    text = geo.read_text()
    assert 'Physical Volume("RIGHT") = {vb[1]};' in text
    geo.write_text(text.replace('Physical Volume("RIGHT") = {vb[1]};', 'Physical Volume("RIGHT") = {va[1], vb[1]};'))
    build_fails(tmp_path, capsys, GMSH_MODEL + SUPPORT + OUTPUT, "model.file", "box.geo's mesh", "tagged once")
