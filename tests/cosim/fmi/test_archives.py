"""FMU archives that cannot be run safely are refused before a run directory exists;
extraction is private to the process and leaves nothing behind."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from cosim.fmi import archive
from cosim.master.run import run_experiment

EXPERIMENT = """
[[fmu]]
path = "{fmu}"
instance = "tank"

[[action]]
name = "inflow"
input = "inflow"
levels = [0.05, 0.2]

[[sensor]]
output = "level"

[window]
samples = 2

[schedule]
prelearning = 3
active = 3
"""


def rewritten(source: Path, target: Path, rename=None, extra=(), xml=None) -> Path:
    """A copy of the FMU with entries renamed, entries added (name, data, mode) or the XML edited."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for entry in old.infolist():
            data = old.read(entry)
            name = rename(entry.filename) if rename else entry.filename
            if entry.filename == "modelDescription.xml" and xml:
                data = xml(data.decode()).encode()
            new.writestr(name, data)
        for name, data, mode in extra:
            info = zipfile.ZipInfo(name)
            info.external_attr = mode << 16
            new.writestr(info, data)
    return target


def cogmech_run(tmp_path: Path, fmu: Path) -> subprocess.CompletedProcess:
    path = tmp_path / "experiment.toml"
    path.write_text(EXPERIMENT.format(fmu=fmu))
    return subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(tmp_path / "run"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )


CASES = {
    "absolute": ({"extra": [("/cogmech-planted", b"x", stat.S_IFREG | 0o644)]}, "has an absolute path"),
    "dotdot": ({"extra": [("resources/../../planted", b"x", stat.S_IFREG | 0o644)]}, "leads outside the FMU"),
    "symlink": ({"extra": [("resources/link", b"/etc/passwd", stat.S_IFLNK | 0o777)]}, "is a symbolic link"),
    "platform": ({"rename": lambda n: n.replace("binaries/linux64", "binaries/win64")}, "no binary for this"),
    "identifier": (
        {"xml": lambda x: x.replace('modelIdentifier="drain_tank"', 'modelIdentifier="../drain_tank"')},
        "is not a plain C identifier",
    ),
}


@pytest.mark.parametrize("case", list(CASES))
def test_an_archive_that_cannot_run_safely_is_refused_in_one_line(tmp_path, drain_tank_fmu, case):
    edits, message = CASES[case]
    fmu = rewritten(drain_tank_fmu, tmp_path / f"{case}.fmu", **edits)
    result = cogmech_run(tmp_path, fmu)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "run").exists()
    assert not Path("/cogmech-planted").exists() and not (tmp_path.parent / "planted").exists()


def test_an_archive_larger_than_the_limit_is_refused_before_it_is_written(tmp_path, drain_tank_fmu):
    model_identifier = "drain_tank"
    with pytest.raises(archive.FMUArchiveError, match="unpacks to .* more than the limit"):
        archive.check(drain_tank_fmu, model_identifier, limit=1000)
    target = tmp_path / "unpacked"
    target.mkdir()
    with pytest.raises(archive.FMUArchiveError, match="more than the limit"):
        archive.extract(drain_tank_fmu, target, limit=1000)
    # the declared sizes are checked first: nothing was written
    assert not any(target.iterdir())


def test_extraction_is_private_and_a_dead_process_leaves_nothing_behind(tmp_path, drain_tank_fmu):
    root = Path(tempfile.gettempdir()) / f"cogmech-{os.getuid()}"
    root.mkdir(mode=0o700, exist_ok=True)
    stale = root / "pid-999999999"  # beyond any pid this kernel hands out: a process that died
    stale.mkdir(exist_ok=True)
    # a new process extracts the FMU: it removes the dead one's directory first, its own at exit
    code = (
        "import sys; from pathlib import Path; from cosim.fmi import archive\n"
        f"d = Path(archive.unzip_directory(Path({str(drain_tank_fmu)!r})))\n"
        "print(d); assert (d / 'binaries' / 'linux64' / 'drain_tank.so').exists()\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    directory = Path(result.stdout.strip())
    assert directory.parent.parent == root and directory.parent.name.startswith("pid-")
    assert not stale.exists() and not directory.parent.exists()
    assert stat.S_IMODE(root.stat().st_mode) == 0o700
    own = Path(archive.unzip_directory(drain_tank_fmu))
    assert stat.S_IMODE(own.stat().st_mode) == 0o700 and own.parent == root / f"pid-{os.getpid()}"
    # a run of a foreign FMU: its workers' copies are gone when it ends, crashed or not
    path = tmp_path / "tank.toml"
    path.write_text(EXPERIMENT.format(fmu=drain_tank_fmu))
    before = {p.name for p in root.glob("pid-*")}
    run_experiment(path, [0, 1], out=tmp_path / "run")
    # other processes of this user (another test session) may come and go meanwhile: what is
    # new must belong to a live process, so no worker that has ended left its copy behind
    new = {p.name for p in root.glob("pid-*")} - before
    assert all(_alive(int(name.removeprefix("pid-"))) for name in new), new


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_an_fmu_whose_binary_lacks_an_fmi_function_is_refused_before_it_runs(tmp_path, drain_tank_no_step_fmu):
    result = cogmech_run(tmp_path, drain_tank_no_step_fmu)
    assert result.returncode == 2, result.stderr
    assert "its binary drain_tank.so lacks fmi2DoStep; re-export the FMU" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "run").exists()


def test_a_binary_that_does_not_load_is_refused_with_the_loaders_words(tmp_path, drain_tank_fmu):
    # a text file where the shared library should be: the dynamic loader refuses it
    fmu = rewritten(drain_tank_fmu, tmp_path / "broken.fmu", rename=lambda n: n.replace(".so", ".so.real"))
    with zipfile.ZipFile(fmu, "a") as archive_file:
        archive_file.writestr("binaries/linux64/drain_tank.so", "not an ELF file")
    result = cogmech_run(tmp_path, fmu)
    assert result.returncode == 2, result.stderr
    assert "its binary drain_tank.so does not load here" in result.stderr and "Traceback" not in result.stderr


def test_the_unpacked_size_limit_is_set_per_fmu_in_the_experiment_file(tmp_path, drain_tank_fmu):
    path = tmp_path / "tank.toml"
    path.write_text(
        EXPERIMENT.format(fmu=drain_tank_fmu).replace(
            'instance = "tank"', 'instance = "tank"\nmax_unpacked_mib = 0.001'
        )
    )
    result = subprocess.run(
        [sys.executable, "-m", "cosim.cli", "run", str(path), "--out", str(tmp_path / "run"), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "more than the limit of 0 MiB" in result.stderr, result.stderr
    assert not (tmp_path / "run").exists()


def inflating(source: Path, target: Path, mib: int) -> Path:
    """The FMU with a file of ``mib`` MiB of zeros added: a few hundred kB packed, about 1000:1."""
    rewritten(source, target)
    with zipfile.ZipFile(target, "a", zipfile.ZIP_DEFLATED) as zipped, zipped.open("resources/zeros.bin", "w") as sink:
        for _ in range(mib):
            sink.write(bytes(2**20))
    return target


def test_an_archive_that_inflates_beyond_any_real_fmu_is_refused_unless_allowed(tmp_path, drain_tank_fmu, monkeypatch):
    bomb = inflating(drain_tank_fmu, tmp_path / "bomb.fmu", 64)
    assert bomb.stat().st_size < 2**20  # 64 MiB from less than 1 MiB: far beyond the 200:1 default
    result = cogmech_run(tmp_path, bomb)
    assert result.returncode == 2, result.stderr
    assert "that unpack to 64 MiB" in result.stderr and "refused as a zip bomb" in result.stderr
    assert "COGMECH_MAX_COMPRESSION_RATIO" in result.stderr and not (tmp_path / "run").exists()
    monkeypatch.setenv("COGMECH_MAX_COMPRESSION_RATIO", "5000")
    archive.check(bomb, "drain_tank")  # raised by the user: accepted


def _unzip_in_worker(path: str, answer) -> None:
    answer.put(archive.unzip_directory(Path(path)))


def test_a_worker_process_uses_its_parents_extraction_and_other_processes_their_own(tmp_path, drain_tank_fmu):
    import multiprocessing

    own = archive.unzip_directory(drain_tank_fmu)
    context = multiprocessing.get_context("forkserver")
    answer = context.Queue()
    worker = context.Process(target=_unzip_in_worker, args=(str(drain_tank_fmu), answer))
    worker.start()
    shared = answer.get(timeout=60)
    worker.join(timeout=60)
    assert shared == own  # extracted once, for the run and its workers
    code = (
        "from pathlib import Path; from cosim.fmi import archive\n"
        f"print(archive.unzip_directory(Path({str(drain_tank_fmu)!r})))"
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert other != own and Path(other).parent.name != f"pid-{os.getpid()}"
