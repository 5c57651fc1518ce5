"""A sweep's published step logs read back as one table (the parts ``sweep`` publishes).

Only whole batches are ever published, so what is read here is complete batch by batch
while the sweep still runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from cosim.study import sweep_layout

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow.compute


def _dataset(sweep_dir: str | Path):
    """The published parts as one pyarrow dataset, with the union of their columns.

    Pre-learning parts have no policy-report columns, so every part's schema is read
    and unified (DuckDB: ``read_parquet('steps/**/*.parquet', hive_partitioning=true,
    union_by_name=true)``).
    """
    import pyarrow as pa
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    root = sweep_layout.steps_dir(sweep_dir)
    files = sorted(str(p) for p in root.glob("agent=*/batch=*/*.parquet"))
    if not files:
        raise FileNotFoundError(f"{root}: no published batches (is {sweep_dir} a sweep directory?)")
    partitions = pa.schema([("agent", pa.string()), ("batch", pa.int32())])
    schema = pa.unify_schemas([pq.read_schema(f) for f in files] + [partitions])
    return ds.dataset(
        files,
        schema=schema,
        format="parquet",
        partition_base_dir=str(root),
        partitioning=ds.partitioning(partitions, flavor="hive"),
    )


def sweep_columns(sweep_dir: str | Path) -> list[str]:
    return list(_dataset(sweep_dir).schema.names)


def read_sweep(
    sweep_dir: str | Path, columns: list[str] | None = None, filters: pyarrow.compute.Expression | None = None
) -> pd.DataFrame:
    """The published step logs of a sweep as one pandas DataFrame (with ``agent`` and ``batch`` columns)."""
    return _dataset(sweep_dir).to_table(columns=columns, filter=filters).to_pandas()
