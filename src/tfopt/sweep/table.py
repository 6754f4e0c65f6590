"""The sweep's table: one row per scenario (pyarrow; Parquet or CSV), written atomically."""

from __future__ import annotations

import json
from pathlib import Path

from tfopt.io import atomic_path
from tfopt.sweep.spec import Sweep

RESULT_COLUMNS = ("success", "message", "cost", "final_time", "miss_distance", "wall_time_s")
FLOAT_COLUMNS = ("cost", "final_time", "miss_distance", "wall_time_s")


# --------------------------------------------------------------------------- the table

def _failure(point: dict, index: int, message: str) -> dict:
    return {"index": index, **point, "success": False, "message": message,
            **dict.fromkeys(FLOAT_COLUMNS)}


def to_table(sweep: Sweep, rows: dict[int, dict]):
    """The rows (by index) as a :class:`pyarrow.Table`, ordered by index; NaN is null."""
    import pyarrow as pa

    ordered = [rows[i] for i in sorted(rows)]
    columns = {"index": pa.array([r["index"] for r in ordered], pa.int64())}
    for axis in sweep.axes:
        values = [r[axis] for r in ordered]
        sample = [p[axis] for p in sweep.points[:1]]  # typed even when no row is done
        columns[axis] = pa.array(values) if values else pa.array(sample).slice(0, 0)
    columns["success"] = pa.array([r["success"] for r in ordered], pa.bool_())
    columns["message"] = pa.array([r["message"] for r in ordered], pa.string())
    for name in FLOAT_COLUMNS:
        columns[name] = pa.array([r[name] for r in ordered], pa.float64())
    meta = {"tfopt.sweep.digest": sweep.digest, "tfopt.sweep.file": str(sweep.path),
            "tfopt.sweep.scenarios": str(len(sweep))}
    return pa.table(columns).replace_schema_metadata(meta)


def _write_table(table, output: Path, as_csv: bool) -> None:
    import pyarrow as pa

    with atomic_path(output) as tmp:
        if as_csv:
            import pyarrow.csv as pacsv

            for i, field in enumerate(table.schema):  # CSV has no lists: write them as JSON
                if pa.types.is_list(field.type):
                    text = [json.dumps(v) for v in table.column(i).to_pylist()]
                    table = table.set_column(i, field.name, pa.array(text, pa.string()))
            pacsv.write_csv(table, tmp)
        else:
            import pyarrow.parquet as pq

            pq.write_table(table, tmp)


