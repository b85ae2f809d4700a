"""app/tables.py: Parquet columns with their declared or inferred Arrow types, read back."""
from __future__ import annotations

import pyarrow.parquet as pq
import pytest

from reachable_space_ros.app.tables import read_parquet, rows_to_columns, write_parquet


def test_columns_round_trip_with_their_types(tmp_path) -> None:
    rows = [{"config": 0, "status": "OK", "volume": 0.5, "n": 3, "flag": True, "none": None},
            {"config": 1, "status": "EMPTY", "volume": None, "n": None, "flag": False,
             "none": None}]
    path = write_parquet(rows_to_columns(rows), tmp_path / "t.parquet", {"volume": "float64"})
    schema = pq.read_schema(path)
    assert [(f.name, str(f.type)) for f in schema] == [
        ("config", "int64"), ("status", "string"), ("volume", "double"), ("n", "int64"),
        ("flag", "bool"), ("none", "double")]
    assert read_parquet(path) == rows_to_columns(rows)
    assert rows_to_columns([]) == {}
    with pytest.raises(ValueError, match="unknown column type"):
        write_parquet({"a": [1]}, tmp_path / "u.parquet", {"a": "int8"})
