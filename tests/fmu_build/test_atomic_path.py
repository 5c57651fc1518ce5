"""fmu_build's atomic writer: the target whole or as it was, the temporary file named by the shared rule."""

import os

import pytest

from fmu_build.atomic_file import atomic_path


def test_the_content_is_written_through_a_hidden_file_of_this_process(tmp_path):
    target = tmp_path / "beam.fmu"
    with atomic_path(target) as partial:
        assert partial.name == f".beam.fmu.{os.getpid()}.partial"
        partial.write_bytes(b"PK")
    assert target.read_bytes() == b"PK"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["beam.fmu"]


def test_a_failed_write_leaves_the_old_file_and_no_partial_one(tmp_path):
    target = tmp_path / "beam.fmu"
    target.write_bytes(b"old")
    with pytest.raises(OSError, match="disk full"), atomic_path(target) as partial:
        partial.write_bytes(b"half")
        raise OSError("disk full")
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["beam.fmu"]
