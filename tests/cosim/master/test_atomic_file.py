"""cosim's atomic writer: the target whole or as it was, the temporary file named by the shared rule."""

import os

import pytest

from cosim.master.atomic_file import write_atomically


def test_the_content_is_written_through_a_hidden_file_of_this_process(tmp_path):
    target = tmp_path / "summary.json"
    seen = []

    def write(partial):
        seen.append(partial.name)
        partial.write_text("{}")

    write_atomically(target, write)
    assert seen == [f".summary.json.{os.getpid()}.partial"]
    assert target.read_text() == "{}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_a_failed_write_leaves_the_old_file_and_no_partial_one(tmp_path):
    target = tmp_path / "summary.json"
    target.write_text("old")

    def fail(partial):
        partial.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        write_atomically(target, fail)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]
