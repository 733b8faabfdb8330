"""The results table, ``DIR/results.parquet``: its columns, and its rows kept on disk as they finish.

Columns, one row per experiment:

* ``index`` (its position in the sweep), ``id``, ``status`` (``ok``, ``diverged``, ``error``), ``message``,
  ``controller``;
* every swept key path as its own column (named by the path, e.g. ``controller.k1``), typed from its values:
  booleans, integers, numbers or strings; a list or mapping value is stored as its JSON text;
* every scalar field of :class:`nsppc.metrics.RunMetrics` (SI units; typed from its annotations), the hold
  summary of :mod:`nsppc.sweep.task` and the task's ``task_wall_s`` and ``task_cpu_s`` [s] and
  ``worker_peak_rss_mb`` [MB].

:class:`ResultTable` rewrites the file atomically (:mod:`nsppc.atomic`) at most once per ``flush_interval`` while
rows arrive and once at the end, so an interrupt loses no finished row and a crash at most the last interval's.
"""

from __future__ import annotations

import json
import time
import types
import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, get_args, get_origin, get_type_hints

import pyarrow as pa
import pyarrow.parquet as pq

from nsppc.atomic import atomic_open
from nsppc.errors import NsppcError
from nsppc.metrics import RunMetrics
from nsppc.sweep.task import HOLD_COLUMNS, TASK_COLUMNS

__all__ = ["ResultTable", "build_schema", "column_value", "read_results"]

_SCALARS: dict[Any, pa.DataType] = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}


def _arrow_type(hint: Any) -> pa.DataType | None:
    """The Arrow type of a scalar annotation (``X | None`` as ``X``), or ``None`` for a non-scalar one."""
    if get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in get_args(hint) if a is not type(None)]
        return _arrow_type(options[0]) if len(options) == 1 else None
    return _SCALARS.get(hint)


def _value_type(values: Iterable[Any]) -> pa.DataType:
    """The column type of a swept key from the values it takes (JSON text for lists and mixtures)."""
    items = list(values)
    if all(isinstance(v, bool) for v in items):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in items):
        return pa.int64()
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in items):
        return pa.float64()
    return pa.string()


def column_value(value: Any, kind: pa.DataType) -> Any:
    """A swept value as its column stores it: as is, or as JSON text in a string column of non-strings."""
    if kind == pa.string() and not isinstance(value, str):
        return json.dumps(value)
    if kind == pa.float64() and value is not None:
        return float(value)
    return value


def build_schema(swept: Mapping[str, Iterable[Any]]) -> pa.Schema:
    """The table's schema for the given swept keys (key path → every value it can take)."""
    fields = [
        pa.field("index", pa.int64()),
        pa.field("id", pa.string()),
        pa.field("status", pa.string()),
        pa.field("message", pa.string()),
        pa.field("controller", pa.string()),
    ]
    fields += [pa.field(key, _value_type(values)) for key, values in swept.items()]
    names = {f.name for f in fields}
    for name, hint in get_type_hints(RunMetrics).items():
        kind = _arrow_type(hint)
        if kind is not None and name not in names:
            fields.append(pa.field(name, kind))
    fields += [pa.field("holds", pa.int64()), pa.field("unsettled_holds", pa.int64())]
    fields += [pa.field(name, pa.float64()) for name in (*HOLD_COLUMNS, *TASK_COLUMNS)]
    return pa.schema(fields)


def read_results(path: Path) -> pa.Table:
    """Read a results table.

    Raises:
        NsppcError: The file is not a readable Parquet table with an ``id`` column.
    """
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as error:
        raise NsppcError(f"{path}: not a readable results table ({error})") from None
    if "id" not in table.column_names:
        raise NsppcError(f"{path}: not a results table of nsppc sweep (no 'id' column)")
    return table


class ResultTable:
    """The rows of a sweep, rewritten to ``path`` atomically as they arrive.

    Args:
        path: The Parquet file (``DIR/results.parquet``).
        schema: The columns of the new rows (:func:`build_schema`).
        flush_interval: Least time between two rewrites while rows arrive [s].
    """

    def __init__(self, path: Path, schema: pa.Schema, flush_interval: float = 1.0) -> None:
        self.path = path
        self.schema = schema
        self.flush_interval = flush_interval
        self._rows: dict[str, dict[str, Any]] = {}
        self._dirty = False
        self._last_flush = time.monotonic()

    def load(self) -> set[str]:
        """Take in the rows already in ``path`` (``--resume``) and return the ids of those that are done.

        A row whose run failed (``status: "error"``) is not done: ``--resume`` runs it again and its new row
        replaces it. Empty without a file.

        Columns of the old rows that the new schema lacks are kept (a sweep file that changed between runs).

        Raises:
            NsppcError: The file exists but is not a results table.
        """
        if not self.path.exists():
            return set()
        table = read_results(self.path)
        for field in table.schema:
            if field.name not in self.schema.names:
                self.schema = self.schema.append(field)
        for row in table.to_pylist():
            self._rows[str(row["id"])] = row
        return {key for key, row in self._rows.items() if row.get("status") != "error"}

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Every row held (old and new), in sweep order."""
        return sorted(self._rows.values(), key=lambda row: row.get("index") or 0)

    def add(self, row: dict[str, Any]) -> None:
        """Add a finished row; rewrite the file if the last rewrite is ``flush_interval`` old."""
        self._rows[str(row["id"])] = row
        self._dirty = True
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def table(self) -> pa.Table:
        """Every row held, as an Arrow table of :attr:`schema`."""
        return pa.Table.from_pylist(self.rows, schema=self.schema)

    def flush(self) -> None:
        """Rewrite the file with every row held (atomically), if a row arrived since the last rewrite."""
        if not self._dirty:
            return
        table = self.table()
        with atomic_open(self.path, "wb") as file:
            pq.write_table(table, file)
        self._dirty = False
        self._last_flush = time.monotonic()
