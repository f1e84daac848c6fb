"""The benchmark scripts' CSV files, read without Sphinx (the ``benchmark-tables`` directive's data).

Each ``benchmarks/*.py`` script writes its table with ``benchmarks/_common.py:
write_results`` to ``docs/benchmarks/<name>.csv``: ``#`` comment lines first (``machine: ...``,
``date: ...``, then what was measured and how to rerun it), a header row, one row per
measurement.  This module only parses them, so the tests can check every CSV with the
test extras alone (no docutils).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

CSV_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


@dataclass
class BenchmarkTable:
    """One benchmark CSV: its name, header comments and rows."""

    name: str
    machine: str = ""
    date: str = ""
    notes: list[str] = field(default_factory=list)
    columns: list[str] = field(default_factory=list)
    rows: list[list[str]] = field(default_factory=list)


def read_table(path: Path) -> BenchmarkTable:
    """Parse a ``write_results`` CSV: ``# key: value`` / ``# text`` comment lines, then the table."""
    table = BenchmarkTable(path.stem)
    body = []
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#") and not body:
            text = line[1:].strip()
            key, _, value = text.partition(":")
            if key.strip() == "machine" and not table.machine:
                table.machine = value.strip()
            elif key.strip() == "date" and not table.date:
                table.date = value.strip()
            elif text:
                table.notes.append(text)
        elif line.strip():
            body.append(line)
    rows = list(csv.reader(io.StringIO("\n".join(body))))
    if not rows:
        raise ValueError(f"{path}: no header row after the comments")
    table.columns, table.rows = rows[0], rows[1:]
    bad = [k for k, row in enumerate(table.rows, start=2) if len(row) != len(table.columns)]
    if bad:
        raise ValueError(f"{path}: rows {bad} do not have {len(table.columns)} fields like the header")
    return table


def tables(names: list[str] | None = None, directory: Path = CSV_DIR) -> list[BenchmarkTable]:
    """Every CSV in ``directory`` (sorted by name), or the named ones (an unknown name is an error)."""
    if names:
        missing = [n for n in names if not (directory / f"{n}.csv").exists()]
        if missing:
            raise ValueError(f"benchmark-tables: no {', '.join(missing)} in {directory} (run the benchmark)")
        return [read_table(directory / f"{n}.csv") for n in names]
    return [read_table(p) for p in sorted(directory.glob("*.csv"))]
