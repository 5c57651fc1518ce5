"""Where the agent keeps what it compiles, and the switch that turns JAX's persistent cache off."""

import os
import subprocess
import sys
from pathlib import Path

from repo_paths import REPO

from agent.compilation_cache import cache_directory, switched_off, write_entry

PROGRAM = (
    "import jax, jax.numpy as jnp; from agent.compilation_cache import enable_compilation_cache; "
    "print(enable_compilation_cache()); jax.jit(lambda x: x * 2 + 1)(jnp.arange(3.0)).block_until_ready()"
)


def test_the_cache_lives_under_the_users_cache_directory(monkeypatch, tmp_path):
    monkeypatch.delenv("COGMECH_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_directory() == tmp_path / "xdg" / "cogmech"
    monkeypatch.setenv("COGMECH_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_directory() == tmp_path / "mine"
    for word in ("0", "off", "False", " no "):
        monkeypatch.setenv("COGMECH_JAX_CACHE", word)
        assert switched_off("COGMECH_JAX_CACHE")
    monkeypatch.setenv("COGMECH_JAX_CACHE", "1")
    assert not switched_off("COGMECH_JAX_CACHE")


def _run(tmp_path: Path, **environment: str) -> str:
    env = {"PATH": "/usr/bin:/bin", "PYTHONPATH": str(REPO), "HOME": str(tmp_path), **environment}
    done = subprocess.run([sys.executable, "-c", PROGRAM], env=env, capture_output=True, text=True, check=True)
    return done.stdout.strip()


def test_a_compilation_is_stored_for_the_next_process_unless_switched_off(tmp_path):
    on, off = tmp_path / "on", tmp_path / "off"
    assert _run(tmp_path, COGMECH_CACHE_DIR=str(on)) == str(on / "jax")
    assert any((on / "jax").iterdir())
    assert _run(tmp_path, COGMECH_CACHE_DIR=str(off), COGMECH_JAX_CACHE="off") == "None"
    assert not (off / "jax").exists()


def test_an_entry_is_written_through_a_hidden_file_of_this_process(tmp_path, monkeypatch):
    renamed, replace = [], os.replace

    def spy(source, target):
        renamed.append(Path(source).name)
        replace(source, target)

    monkeypatch.setattr(os, "replace", spy)
    write_entry(tmp_path / "spectral_radius" / "abc", b"0x1.8p+0")
    assert renamed == [f".abc.{os.getpid()}.partial"]
    assert (tmp_path / "spectral_radius" / "abc").read_bytes() == b"0x1.8p+0"
    assert [p.name for p in (tmp_path / "spectral_radius").iterdir()] == ["abc"]


def test_an_entry_that_cannot_be_written_is_left_out(tmp_path):
    (tmp_path / "kernels").write_text("a file where the cache wants a directory")
    write_entry(tmp_path / "kernels" / "abc", b"data")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kernels"]
