"""Which directories a run may write into, and where its resolved experiment is.

A run writes only into a directory that is empty (or new), or one that is already a
cogmech run's: it holds the marker file ``.cogmech-run`` that every run writes first.
Anything else a user owns is refused, never removed or overwritten. The marker names the
run's resolved copy of its experiment: ``experiment.toml``, or ``experiment.resolved.toml``
when the user's own experiment file is ``RUN_DIR/experiment.toml`` (the run never
replaces an input). A directory of an older cogmech, without the marker, has its copy
under ``experiment.toml``.
"""

from __future__ import annotations

import json
from pathlib import Path

MARKER = ".cogmech-run"
DEMO_MARKER = ".cogmech-demo"  # `cogmech demo`'s output directory: it may replace what it wrote there
RESOLVED = "experiment.toml"
RESOLVED_BESIDE_INPUT = "experiment.resolved.toml"
# what may already be in a new run's directory: its lock, a sweep worker's claim on it
_TOLERATED = {".lock", "worker.json"}


class NotARunDirectory(ValueError):
    """The directory holds what a user owns, not a cogmech run's output."""


def check_writable(run_dir: Path, inputs: tuple[Path, ...] = ()) -> None:
    """Refuse ``run_dir`` if it is a non-empty directory of something else than a run."""
    if not run_dir.exists():
        return
    if not run_dir.is_dir():
        raise NotARunDirectory(f"--out {run_dir}: a file, not a directory; choose another --out")
    if (run_dir / MARKER).is_file():
        return
    own = {path.resolve() for path in inputs}
    foreign = sorted(e.name for e in run_dir.iterdir() if e.name not in _TOLERATED and e.resolve() not in own)
    if foreign:
        shown = ", ".join(foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise NotARunDirectory(
            f"--out {run_dir}: the directory holds files that are not a cogmech run's ({shown}); "
            "nothing in it is replaced: choose an empty or new directory"
        )


def foreign_output(directory: Path, marker: str, kind: str) -> str | None:
    """Why ``directory`` may not take a ``kind``'s output (a file; a non-empty directory without
    ``marker``, the file that kind of output holds), or None if it may."""
    if not directory.exists():
        return None
    if not directory.is_dir():
        return f"--out {directory}: a file, not a directory"
    if not (directory / marker).is_file() and any(directory.iterdir()):
        return (
            f"--out {directory}: the directory holds files that are not a cogmech {kind}'s; nothing in it is "
            "replaced: choose an empty or new directory"
        )
    return None


def resolved_name(run_dir: Path, experiment_path: Path) -> str:
    """The name of the run's resolved copy: not that of its input experiment file."""
    target = run_dir / RESOLVED
    if target.exists() and target.resolve() == experiment_path.resolve():
        return RESOLVED_BESIDE_INPUT
    return RESOLVED


def mark(run_dir: Path, experiment_name: str) -> None:
    """Claim ``run_dir`` as this run's: the marker, naming the resolved experiment's file."""
    (run_dir / MARKER).write_text(json.dumps({"experiment": experiment_name}) + "\n")


def resolved_experiment(run_dir: str | Path) -> Path:
    """The run's resolved experiment file (the marker names it; an older run's is ``experiment.toml``)."""
    run_dir = Path(run_dir)
    try:
        name = json.loads((run_dir / MARKER).read_text())["experiment"]
    except (OSError, ValueError, KeyError, TypeError):
        return run_dir / RESOLVED
    return run_dir / Path(str(name)).name
