"""Whether two sets of runs (OUT_DIR/<name>/ from benchmarks/run_examples.sh) hold the same step logs and snapshots.

Value for value, whatever the part files: a column a part lacks reads as missing, as does
a row without the value. A column only AFTER_DIR's logs have is named on the run's line
and does not count as a difference. Prints one line per run; exits 1 if any differs.

    .venv/bin/python -m benchmarks.same_step_logs BEFORE_DIR AFTER_DIR
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq


def step_log(run_dir: Path) -> pd.DataFrame:
    parts = [pq.read_table(p).to_pandas() for p in sorted((run_dir / "steps").glob("*.parquet"))]
    log = pd.concat(parts, ignore_index=True)
    return log.sort_values(["seed", "step"], kind="stable").reset_index(drop=True)


def missing(value) -> bool:
    return value is None or (isinstance(value, float) and np.isnan(value))


def same_cell(u, v) -> bool:
    if missing(u) or missing(v):
        return missing(u) and missing(v)
    if isinstance(u, str):
        return u == v
    u, v = np.asarray(u), np.asarray(v)
    return np.array_equal(u, v, equal_nan=u.dtype.kind == "f")


def added_columns(before: Path, after: Path) -> list[str]:
    """Columns only the later log has (a new column is a change the line names, not a difference)."""
    return [c for c in step_log(after).columns if c not in step_log(before).columns]


def differences(before: Path, after: Path) -> list[str]:
    a, b = step_log(before), step_log(after)
    b = b[[c for c in b.columns if c in a.columns]]  # every column the earlier log has, in its order
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return [f"columns or rows differ: {list(a.columns)} ({len(a)}) vs {list(b.columns)} ({len(b)})"]
    found = [f"column {c} differs" for c in a.columns if not all(map(same_cell, a[c], b[c]))]
    for snapshot in sorted((before / "snapshots").glob("*.npz")):
        x, y = np.load(snapshot), np.load(after / "snapshots" / snapshot.name)
        if sorted(x.files) != sorted(y.files) or any(not np.array_equal(x[k], y[k], equal_nan=True) for k in x.files):
            found.append(f"snapshot {snapshot.name} differs")
    return found


def main(before: Path, after: Path) -> int:
    ok = True
    for run in sorted(p for p in before.iterdir() if p.is_dir()):
        found = differences(run, after / run.name)
        rows = len(step_log(run))
        snapshots = len(list((run / "snapshots").glob("*.npz")))
        added = added_columns(run, after / run.name)
        new = f"; new columns: {', '.join(added)}" if added else ""
        print(f"{run.name}: " + ("; ".join(found) if found else f"identical ({rows} rows, {snapshots} snapshots{new})"))
        ok &= not found
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), Path(sys.argv[2])))
