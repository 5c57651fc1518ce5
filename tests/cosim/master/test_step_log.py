"""The step log's parts built from column blocks hold what pyarrow makes of the same rows.

The reference is pyarrow's own ``Table.from_pylist`` of the rows as Python values, the
way parts were written one row at a time.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from cosim.master.step_log import StepLog

SCHEMA = pa.schema(
    [
        ("seed", pa.int64()),
        ("phase", pa.string()),
        ("time", pa.float64()),
        ("window", pa.list_(pa.float64())),
        ("belief", pa.list_(pa.float64())),
        ("grid", pa.list_(pa.list_(pa.float64()))),
        ("count", pa.int64()),
        ("flag", pa.bool_()),
        ("chosen", pa.float64()),
    ]
)


def blocks(rng):
    """Two interactions of three and two seeds; the first (pre-learning) reports nothing."""
    first = {
        "seed": np.array([0, 1, 2], np.int64),
        "phase": ["prelearning"] * 3,
        "time": np.full(3, 1.0),
        "window": rng.normal(size=(3, 6)),
    }
    second = {
        "seed": np.array([0, 2], np.int64),
        "phase": ["active"] * 2,
        "time": np.full(2, 2.0),
        "window": rng.normal(size=(2, 6)),
        "belief": rng.random((2, 4)).astype(np.float32),
        "grid": np.array([[[1.0, np.nan], [0.5, 2.0], [3.0, 4.0]], [[0.0, 1.0], [np.nan, 2.0], [1.0, 1.0]]]),
        "count": np.array([3, 7], np.int64),
        "flag": np.array([True, False]),
        "chosen": np.array([0.25, -1.5], np.float32),
    }
    return [(first, 3), (second, 2)]


def as_rows(block, count):
    return [{k: (v[i].tolist() if isinstance(v, np.ndarray) else v[i]) for k, v in block.items()} for i in range(count)]


def through_parquet(table, path):
    """``table`` as a part reads back (Parquet names a list's items ``element``)."""
    pq.write_table(table, path)
    return pq.read_table(path)


def same_values(a, b) -> bool:
    """Equal, value for value, NaN equal to NaN."""
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(same_values(u, v) for u, v in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return list(a) == list(b) and all(same_values(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return type(a) is type(b) and a == b


def same_table(a, b) -> bool:
    return a.schema.equals(b.schema) and same_values(a.to_pylist(), b.to_pylist())


def written(tmp_path, log_blocks, schema):
    log = StepLog(tmp_path / "steps")
    log.schema = schema
    for block, count in log_blocks:
        log.append_block(block, count)
    log.flush()
    (part,) = sorted((tmp_path / "steps").glob("part-*.parquet"))
    return pq.read_table(part)


def test_blocks_written_by_schema_equal_pyarrows_table_of_the_rows(tmp_path):
    log_blocks = blocks(np.random.default_rng(3))
    rows = [row for block, count in log_blocks for row in as_rows(block, count)]
    table = written(tmp_path, log_blocks, SCHEMA)
    assert table.schema.equals(SCHEMA)
    reference = through_parquet(pa.Table.from_pylist(rows, schema=SCHEMA), tmp_path / "reference.parquet")
    assert same_table(table, reference)  # NaN and nulls where pyarrow puts them


def test_a_block_of_other_types_than_the_schema_is_written_as_its_own_rows(tmp_path):
    log_blocks = blocks(np.random.default_rng(4))
    log_blocks[1][0]["count"] = np.array(["three", "seven"])  # strings where the schema says int64
    rows = [row for block, count in log_blocks for row in as_rows(block, count)]
    table = written(tmp_path, log_blocks, SCHEMA)
    columns = list(dict.fromkeys(key for row in rows for key in row))
    reference = pa.table({key: [row.get(key) for row in rows] for key in columns})
    assert same_table(table, through_parquet(reference, tmp_path / "reference.parquet"))
    assert table.column("count").to_pylist() == [None, None, None, "three", "seven"]


def test_single_rows_and_blocks_go_into_one_part(tmp_path):
    log = StepLog(tmp_path / "steps")
    log.append({"seed": np.int64(5), "window": np.array([1.0, 2.0])})
    log.append_block({"seed": np.array([6, 7]), "window": np.ones((2, 2))}, 2)
    log.append_block({"seed": np.array([], np.int64), "window": np.ones((0, 2))}, 0)  # every seed dead: no rows
    log.close()
    table = pq.read_table(tmp_path / "steps" / "part-000000.parquet")
    assert table.to_pylist() == [
        {"seed": 5, "window": [1.0, 2.0]},
        {"seed": 6, "window": [1.0, 1.0]},
        {"seed": 7, "window": [1.0, 1.0]},
    ]
    assert log.rows_written == 3


def test_only_the_text_columns_are_dictionary_encoded(tmp_path):
    """Parquet's column-chunk metadata says how each column was written."""
    written(tmp_path, blocks(np.random.default_rng(5)), SCHEMA)
    (part,) = sorted((tmp_path / "steps").glob("part-*.parquet"))
    row_group = pq.ParquetFile(part).metadata.row_group(0)
    encodings = {
        row_group.column(i).path_in_schema.split(".")[0]: set(row_group.column(i).encodings)
        for i in range(row_group.num_columns)
    }
    dictionary = {name for name, used in encodings.items() if {"PLAIN_DICTIONARY", "RLE_DICTIONARY"} & used}
    assert dictionary == {"phase"}


def test_writing_parts_does_not_import_pandas(tmp_path):
    """pa.array imports pandas to ask whether its argument is a pandas object: the log does
    without it, so a run does not pay pandas' import (0.45 s of CPU)."""
    script = f"""
import sys
import subprocess
import sys

import numpy as np
import pyarrow as pa
from cosim.master.step_log import StepLog
log = StepLog({str(tmp_path / "steps")!r})
log.schema = pa.schema([("phase", pa.string()), ("flag", pa.bool_()), ("window", pa.list_(pa.float64()))])
log.append_block({{"phase": ["active"] * 2, "flag": np.array([True, False]), "window": np.ones((2, 3))}}, 2)
log.flush()
print("pandas" in sys.modules)
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
    table = pq.read_table(tmp_path / "steps" / "part-000000.parquet")
    assert table.to_pylist()[1] == {"phase": "active", "flag": False, "window": [1.0, 1.0, 1.0]}


def test_text_and_flags_of_any_length_read_back_as_written(tmp_path):
    """Non-ASCII and empty strings, and booleans past a byte (Arrow packs them 8 to a byte)."""
    schema = pa.schema([("phase", pa.string()), ("flag", pa.bool_())])
    texts = ["ü", "", "active", "prélearning", "a" * 300, "", "x", "y", "z", "ß", "end"]
    flags = np.array([True, False, True, True, False, False, True, False, True, True, False])
    table = written(tmp_path, [({"phase": texts, "flag": flags}, len(texts))], schema)
    reference = pa.Table.from_pylist([{"phase": t, "flag": bool(f)} for t, f in zip(texts, flags)], schema=schema)
    assert same_table(table, through_parquet(reference, tmp_path / "reference.parquet"))
