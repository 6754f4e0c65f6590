"""The journal beside the table: every finished row appended and fsynced, so a rerun resumes."""

from __future__ import annotations

import json
import os
from pathlib import Path

from tfopt.io import write_text_atomic
from tfopt.sweep.spec import Sweep, SweepError

JOURNAL_SUFFIX = ".journal.jsonl"
JOURNAL_FORMAT = 1


def journal_path(output: str | Path) -> Path:
    return Path(str(output) + JOURNAL_SUFFIX)


def _previous_rows(sweep: Sweep, output: Path, as_csv: bool) -> dict[int, dict]:
    """Finished rows of an earlier run of this sweep to ``output``; a different sweep refused."""
    journal = journal_path(output)
    fresh = (f"to start afresh delete {output} and {journal}, or write to another output")
    if journal.exists():
        lines = journal.read_bytes().split(b"\n")
        try:
            header = json.loads(lines[0])
        except ValueError:
            header = {}
        if not isinstance(header, dict) or header.get("format") != JOURNAL_FORMAT:
            raise SweepError(str(journal), [("", f"not a tfopt sweep journal; {fresh}")])
        if header.get("digest") != sweep.digest:
            raise SweepError(str(output), [("", f"was made by a different sweep than "
                                                f"{sweep.path} (or its base changed); "
                                                f"{fresh}")])
        rows = {}
        # the last line is incomplete if a write was cut short: that row is simply not done
        for number, line in enumerate(lines[1:-1], start=2):
            try:
                row = json.loads(line)
                index = int(row["index"])
            except (ValueError, KeyError, TypeError):
                raise SweepError(str(journal), [("", f"line {number} is corrupt; "
                                                     f"{fresh}")]) from None
            if 0 <= index < len(sweep):
                rows.setdefault(index, row)
        return rows
    if not output.exists():
        return {}
    if not as_csv:
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(output)
            meta = table.schema.metadata or {}
        except Exception:  # any unreadable file: refused below, not overwritten
            meta = {}
        if meta.get(b"tfopt.sweep.digest") == sweep.digest.encode():
            return {r["index"]: r for r in table.to_pylist()}
    raise SweepError(str(output), [("", f"exists and its journal {journal} does not, so it "
                                        f"cannot be resumed; {fresh}")])


class _Journal:
    """Append-only record of finished rows, one JSON line each, flushed and fsynced."""

    def __init__(self, path: Path, sweep: Sweep, rows: dict[int, dict]):
        header = {"format": JOURNAL_FORMAT, "digest": sweep.digest, "sweep": str(sweep.path),
                  "scenarios": len(sweep)}
        # rewritten whole first, so an incomplete last line of an earlier run is dropped
        write_text_atomic(path, "".join(_line(r) for r in [header, *rows.values()]))
        self._file = open(path, "a", encoding="utf-8")

    def append(self, row: dict) -> None:
        self._file.write(_line(row))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _line(obj: dict) -> str:
    return json.dumps(obj, allow_nan=False) + "\n"


# --------------------------------------------------------------------------- running

