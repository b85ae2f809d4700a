"""Result tables as Parquet files (pyarrow): the replay's states and the evaluation's samples.

- ``write_parquet(columns, path, types=None)``: a dict of equally long column lists as one
  Parquet file (zstd-compressed). ``types`` names the Arrow type of a column (``"int64"``,
  ``"float64"``, ``"string"``, ``"bool"``); other columns take the type of their values: all
  bools -> bool, all ints -> int64, numbers -> float64, strings -> string, none at all -> float64
  (None is a null cell). Column order is kept.
- ``rows_to_columns(rows)``: flat dicts (one per row, the keys of the first row) as columns.
- ``read_parquet(path) -> dict[str, list]``: the columns back (tests, tools).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

ARROW_TYPES = ("int64", "float64", "string", "bool")


def _inferred(values: Sequence[Any]) -> str:
    present = [v for v in values if v is not None]
    if not present:
        return "float64"
    if all(isinstance(v, bool) for v in present):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float64"
    return "string"


def rows_to_columns(rows: Sequence[Mapping[str, Any]]) -> dict[str, list]:
    """The rows' values per column (the columns of the first row, in its order)."""
    if not rows:
        return {}
    return {key: [row.get(key) for row in rows] for key in rows[0]}


def write_parquet(columns: Mapping[str, Sequence[Any]], path: Path | str,
                  types: Mapping[str, str] | None = None) -> Path:
    """Write ``columns`` as the Parquet file ``path`` (module docstring); returns the path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    types = dict(types or {})
    fields, arrays = [], []
    for name, values in columns.items():
        kind = types.get(name) or _inferred(values)
        if kind not in ARROW_TYPES:
            raise ValueError(f"unknown column type {kind!r} for {name}")
        arrow_type = {"int64": pa.int64, "float64": pa.float64, "string": pa.utf8,
                      "bool": pa.bool_}[kind]()
        if kind == "string":
            values = [None if v is None else str(v) for v in values]
        fields.append(pa.field(name, arrow_type))
        arrays.append(pa.array(list(values), type=arrow_type))
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd")
    return path


def read_parquet(path: Path | str) -> dict[str, list]:
    """The columns of a Parquet file as Python lists."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(path)).to_pydict()
