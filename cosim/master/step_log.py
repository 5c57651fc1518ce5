"""The run's step log: append-only Parquet, one row per seed per interaction.

Rows are buffered and written as numbered part files under ``steps/`` at least every
``flush_seconds`` of wall time and at the end. A part is written under a hidden temporary
name and renamed, so a run killed at any moment leaves only whole parts behind, and
dataset readers (pyarrow, pandas) skip a hidden file.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from cosim.master.atomic_file import write_atomically

PART_PATTERN = "part-{:06d}.parquet"


class StepLog:
    """``schema`` (pyarrow), once set, is every part's: rows without a column get nulls. Rows
    with a column it lacks, or values of another type, are written with their own columns
    rather than lose anything."""

    def __init__(self, directory: Path, flush_seconds: float = 2.0):
        self.directory = Path(directory)
        self.schema = None
        self.directory.mkdir(parents=True, exist_ok=True)
        self.flush_seconds = flush_seconds
        self.rows: list[dict[str, Any]] = []
        self.parts = 0
        self.rows_written = 0
        self.seconds = 0.0  # wall time spent writing, s
        self._last_flush = time.monotonic()

    def adopt_schema(self, schema) -> None:
        """Every part from now on has ``schema``; the parts already written are rewritten to it
        (one at a time, atomically), their missing columns empty."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.schema = schema
        for part in sorted(self.directory.glob(PART_PATTERN.replace("{:06d}", "*"))):
            table = pq.read_table(part)
            if table.schema.equals(schema):
                continue
            if set(table.schema.names) - set(schema.names):
                continue  # a part with columns the schema lacks is kept as it is, not cut down
            columns = [
                table.column(field.name).cast(field.type)
                if field.name in table.schema.names
                else pa.nulls(len(table), field.type)
                for field in schema
            ]
            widened = pa.Table.from_arrays(columns, schema=schema)

            def write(path: Path, table: pa.Table = widened) -> None:
                pq.write_table(table, path)

            write_atomically(part, write)

    def continue_after_existing_parts(self) -> int:
        """Number the next part after those already here; returns their count."""
        for partial in self.directory.glob(".*.partial"):  # left by a process killed while writing
            partial.unlink()
        self.parts = len(list(self.directory.glob(PART_PATTERN.replace("{:06d}", "*"))))
        return self.parts

    def append(self, row: dict[str, Any]) -> None:
        self.rows.append({key: _plain(value) for key, value in row.items()})

    def maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        self._last_flush = time.monotonic()
        if not self.rows:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        start = time.perf_counter()
        table = None
        if self.schema is not None and {key for row in self.rows for key in row} <= set(self.schema.names):
            try:
                table = pa.Table.from_pylist(self.rows, schema=self.schema)
            except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError):
                table = None  # a report of other types than its policy declared: keep the rows anyway
        if table is None:
            columns = list(dict.fromkeys(key for row in self.rows for key in row))  # the union of the rows' keys
            table = pa.table({key: [row.get(key) for row in self.rows] for key in columns})
        write_atomically(self.directory / PART_PATTERN.format(self.parts), lambda path: pq.write_table(table, path))
        self.parts += 1
        self.rows_written += len(self.rows)
        self.rows = []
        self.seconds += time.perf_counter() - start

    def close(self) -> None:
        self.flush()


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.item() if value.ndim == 0 else value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value
