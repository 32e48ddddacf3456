"""The report's in-memory forms of the episode rows and of their table values, named once.

:func:`agents.report.build.load` gives :data:`Runs`; every module of the report (tables, tests,
comparisons, seeds, figures) reads them, and :func:`agents.report.build.aggregate` turns a set of
rows into an :data:`Aggregate`. The typed results built from them are dataclasses next to the
code that builds them (``build.Summary``, ``compare.Comparisons``, ``seeds.SeedGroup``).
"""

from __future__ import annotations

from typing import Any

#: One episode row as the report reads it: the cells of an
#: :class:`~agents.study.rows.EpisodeRow` by column name (strings such as ``family``), the numbers
#: the report reads as floats (NaN where missing). Its values are of mixed types, read by a
#: metric name held in a variable, hence ``Any``.
Row = dict[str, Any]
#: The ok rows of a run: ``{condition: {scenario_id: row}}``.
Runs = dict[str, dict[str, Row]]
#: Table values of a set of rows by metric name (means; CpK pooled), and ``n`` (rows).
Aggregate = dict[str, float]
#: Table values per condition and group (a family or a visibility level).
Breakdown = dict[str, dict[str, Aggregate]]
#: A JSON object as ``to_json()`` gives it (the structure of ``summary.json``).
JSONObject = dict[str, object]
