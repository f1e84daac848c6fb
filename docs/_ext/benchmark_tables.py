"""Sphinx extension: the benchmark scripts' CSV output rendered as tables at build time.

Each ``benchmarks/*.py`` script writes its table with ``benchmarks/_common.py:
write_results`` to ``docs/benchmarks/<name>.csv``: ``#`` comment lines first (``machine: ...``,
``date: ...``, then what was measured and how to rerun it), a header row, one row per
measurement (read by ``benchmark_csv``).  The directive ``benchmark-tables`` renders every such CSV (or the ones named
as its arguments) as a table under its name, with the machine and date stated once above it,
so the numbers in the docs are always the ones the scripts last wrote.
"""

from __future__ import annotations

from docutils import nodes
from docutils.parsers.rst import Directive

from benchmark_csv import CSV_DIR, BenchmarkTable, tables


def _table_node(table: BenchmarkTable) -> nodes.table:
    tgroup = nodes.tgroup(cols=len(table.columns))
    for _ in table.columns:
        tgroup += nodes.colspec(colwidth=1)
    head = nodes.thead()
    head += _row(table.columns)
    tbody = nodes.tbody()
    for row in table.rows:
        tbody += _row(row)
    tgroup += head
    tgroup += tbody
    node = nodes.table(classes=["benchmark-table"])
    node += tgroup
    return node


def _row(cells: list[str]) -> nodes.row:
    row = nodes.row()
    for cell in cells:
        entry = nodes.entry()
        entry += nodes.paragraph(text=cell)
        row += entry
    return row


class BenchmarkTables(Directive):
    """``.. benchmark-tables:: [name ...]``: the named CSVs of docs/benchmarks/, or all of them."""

    optional_arguments = 100
    has_content = False

    def run(self) -> list[nodes.Node]:
        env = self.state.document.settings.env
        try:
            found = tables(list(self.arguments) or None)
        except ValueError as exc:
            raise self.error(str(exc)) from exc
        env.benchmark_tables_docs = getattr(env, "benchmark_tables_docs", {})
        env.benchmark_tables_docs[env.docname] = (tuple(self.arguments), _csv_names())
        out: list[nodes.Node] = []
        for table in found:
            env.note_dependency(str(CSV_DIR / f"{table.name}.csv"))
            section = nodes.section(ids=[nodes.make_id(f"benchmark-{table.name}")])
            section += nodes.title(text=table.name)
            for note in table.notes:
                section += nodes.paragraph(text=note)
            machine = table.machine or "not recorded"
            date = f", {table.date}" if table.date else ""
            section += nodes.paragraph(text=f"Measured on: {machine}{date}.", classes=["benchmark-machine"])
            section += _table_node(table)
            out.append(section)
        if not found:
            out.append(nodes.paragraph(text="No benchmark has written its table yet."))
        return out


def _csv_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in CSV_DIR.glob("*.csv")))


def _outdated(app, env, added, changed, removed) -> list[str]:
    """Re-read a page with the directive when a CSV was added or removed (changed ones are dependencies)."""
    now = _csv_names()
    return [doc for doc, (_, seen) in getattr(env, "benchmark_tables_docs", {}).items() if seen != now]


def _purge(app, env, docname) -> None:
    getattr(env, "benchmark_tables_docs", {}).pop(docname, None)


def _merge(app, env, docnames, other) -> None:
    env.benchmark_tables_docs = getattr(env, "benchmark_tables_docs", {})
    env.benchmark_tables_docs.update(getattr(other, "benchmark_tables_docs", {}))


def setup(app) -> dict:
    app.add_directive("benchmark-tables", BenchmarkTables)
    app.connect("env-get-outdated", _outdated)
    app.connect("env-purge-doc", _purge)
    app.connect("env-merge-info", _merge)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
