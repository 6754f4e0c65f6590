"""The table of costs and times of every case and method (markdown and CSV)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from tfopt.io import write_text_atomic

TABLES = ("table.md", "table.csv")
COLUMNS = ("case", "figure", "eom", "method", "cost", "final_time_s", "miss_distance", "units",
           "success", "wall_time_s", "message")
MD_HEADERS = ("case", "EOM", "method", "J", "final time (s)", "miss distance", "success",
              "solve time (s)")


# --------------------------------------------------------------------------- tables

def _fmt(v, spec):
    return "—" if v is None or not math.isfinite(v) else format(v, spec)


def _write_tables(rows: list[dict], outdir: Path) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(outdir / "table.csv", buf.getvalue())
    lines = ["| " + " | ".join(MD_HEADERS) + " |", "|" + "---|" * len(MD_HEADERS)]
    for r in rows:
        lines.append("| " + " | ".join([
            f"{r['figure']}: {r['case']}", r["eom"], r["method"], _fmt(r["cost"], ".4f"),
            _fmt(r["final_time_s"], ".3f"), _fmt(r["miss_distance"], ".2e") + f" {r['units']}",
            "yes" if r["success"] else "**no**", _fmt(r["wall_time_s"], ".2f")]) + " |")
    write_text_atomic(outdir / "table.md", "\n".join(lines) + "\n")


