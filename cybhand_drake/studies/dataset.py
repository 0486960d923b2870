"""A study's table: one Parquet file per completed run under ``DIR/runs/``.

Each file is ``runs/<run_id>.parquet``, one row, written whole or not at all
(:mod:`cybhand_drake.atomic`: a hidden temporary name, then a rename), so a sweep killed
at any moment leaves only whole rows; readers (pyarrow, pandas) skip hidden files, and
the next sweep removes the leftovers. The run_ids done are the file names.

Every file of a study carries the same columns with the same types, so
``pandas.read_parquet(DIR / "runs")`` (which takes the first file's schema) reads the
whole table; :func:`read_runs` reads it whatever the files hold.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from cybhand_drake.atomic import is_partial, replacing
from cybhand_drake.errors import ResultsError

__all__ = ["RUNS", "STRING_COLUMNS", "completed_ids", "remove_partial_files", "row_schema", "write_row", "read_runs", "conform"]

#: The folder of the run files inside a study's output folder.
RUNS = "runs"
#: Columns that hold text, typed as strings even when a row has none.
STRING_COLUMNS = ("run_id", "controller", "status", "error", "message", "warnings", "worker")


def completed_ids(runs_dir: Path) -> set[str]:
    """The run_ids with a file in ``runs_dir`` (none if it does not exist)."""
    return {p.stem for p in Path(runs_dir).glob("*.parquet") if not p.name.startswith(".")}


def remove_partial_files(runs_dir: Path) -> int:
    """Delete the temporary files an interrupted write left; returns how many there were."""
    partial = [p for p in Path(runs_dir).glob(".*") if is_partial(p)]
    for p in partial:
        p.unlink()
    return len(partial)


def row_schema(row: dict, known: pa.Schema | None = None) -> pa.Schema:
    """The schema of a row: ``known``'s fields first, then the row's other columns.

    A column's type is inferred from its value; text columns (STRING_COLUMNS) are
    strings and a column whose value is None is float64 (a metric without samples).
    """
    fields = list(known) if known is not None else []
    names = {f.name for f in fields}
    for name, value in row.items():
        if name in names:
            continue
        if name in STRING_COLUMNS:
            kind = pa.string()
        elif value is None:
            kind = pa.float64()
        else:
            kind = pa.array([value]).type
        fields.append(pa.field(name, kind))
    return pa.schema(fields)


def write_row(runs_dir: Path, row: dict, schema: pa.Schema) -> Path:
    """Write one run's row as ``runs_dir/<run_id>.parquet``, atomically.

    Columns of ``schema`` the row lacks are nulls of their type.

    Returns:
        the file written.
    """
    runs_dir = Path(runs_dir)
    table = pa.Table.from_pylist([{name: row.get(name) for name in schema.names}], schema=schema)
    final = runs_dir / f"{row['run_id']}.parquet"
    with replacing(final) as tmp:
        pq.write_table(table, tmp)
    return final


def _files(runs_dir: Path) -> list[Path]:
    return sorted(p for p in Path(runs_dir).glob("*.parquet") if not p.name.startswith("."))


def conform(runs_dir: Path) -> pa.Schema | None:
    """Rewrite, atomically, the files that lack a column others have, so that every file has every column.

    Returns:
        the table's schema (None for no files).
    """
    files = _files(runs_dir)
    if not files:
        return None
    schemas = {p: pq.read_schema(p) for p in files}
    unified = pa.unify_schemas(list(schemas.values()), promote_options="permissive")
    for path, schema in schemas.items():
        if set(schema.names) != set(unified.names):
            write_row(runs_dir, pq.read_table(path).to_pylist()[0], unified)
    return unified


def read_runs(out_dir: str | Path) -> pd.DataFrame:
    """The table of a study's output folder, one row per run, in plan order (column ``index``).

    Raises:
        ResultsError: the folder holds no ``runs/``.
    """
    runs_dir = Path(out_dir) / RUNS
    if not runs_dir.is_dir():
        raise ResultsError(f"{out_dir} holds no study results (no {RUNS}/ folder)")
    files = _files(runs_dir)
    if not files:
        return pd.DataFrame({"run_id": pd.Series(dtype=str), "index": pd.Series(dtype=int)})
    schema = pa.unify_schemas([pq.read_schema(p) for p in files], promote_options="permissive")
    table = ds.dataset([str(p) for p in files], schema=schema, format="parquet").to_table()
    return table.to_pandas().sort_values("index", kind="stable").reset_index(drop=True)
