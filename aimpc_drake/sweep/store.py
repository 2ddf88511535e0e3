"""Rows that survive: each finished row is a file of its own, written atomically.

``DIR/rows/part-*.arrow`` holds one row each (an Arrow IPC file: a row's 160-odd columns cost a
fraction of a millisecond to write, a Parquet file's metadata several), written to a temporary
name and renamed, so a killed sweep leaves only whole files and loses only the rows in flight
(``part-*.parquet`` parts are read too).  At the end of a sweep
(and on demand) the parts are compacted into ``DIR/rows.parquet`` (written the same way; the parts
are deleted only after it is in place).  Reading takes the union and keeps the last row per
(scenario_id, method), so a crash between the two steps cannot duplicate a row.
"""

from __future__ import annotations

import itertools
import os
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

from .rows import KEY

ROWS_FILE = "rows.parquet"
PARTS_DIR = "rows"


PART_GLOBS = ("part-*.arrow", "part-*.parquet")   # the row files of DIR/rows


def _pa():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - the [sweep] extra
        raise ValueError("aimpc sweep needs pyarrow: pip install -e \".[sweep]\"") from None
    return pa, pq


def _read(path: Path):
    """One stored table: an Arrow IPC part or a Parquet file."""
    _, pq = _pa()
    if path.suffix == ".arrow":
        import pyarrow.feather as feather
        return feather.read_table(path)
    return pq.read_table(path)


def _table(rows: list[Mapping[str, Any]]):
    pa, _ = _pa()
    return pa.Table.from_pylist([dict(r) for r in rows])


def _concat(tables: list):
    pa, _ = _pa()
    tables = [t for t in tables if t.num_rows]
    if not tables:
        return pa.table({})
    return pa.concat_tables(tables, promote_options="permissive")


class RowStore:
    """The rows of one sweep directory."""

    def __init__(self, out_dir: str | os.PathLike) -> None:
        self.dir = Path(out_dir)
        self.parts = self.dir / PARTS_DIR
        self.parts.mkdir(parents=True, exist_ok=True)
        self._seq = itertools.count()
        self._tag = f"{os.getpid()}-{time.time_ns()}"

    def write(self, row: Mapping[str, Any]) -> Path:
        """Write one row now (atomic: temporary file, then rename)."""
        _pa()
        import pyarrow.feather as feather
        name = f"part-{self._tag}-{next(self._seq):07d}.arrow"
        self.parts.mkdir(parents=True, exist_ok=True)  # recreated if removed under a sweep
        tmp = self.parts / f".{name}.tmp"
        feather.write_feather(_table([row]), tmp, compression="uncompressed")
        final = self.parts / name
        os.replace(tmp, final)
        return final

    def _parts(self) -> list[Path]:
        """The row files in write order (the name carries the writer and its sequence)."""
        return sorted((f for g in PART_GLOBS for f in self.parts.glob(g)),
                      key=lambda f: f.stem)

    def _files(self) -> list[Path]:
        main = self.dir / ROWS_FILE
        return ([main] if main.exists() else []) + self._parts()

    def read_table(self):
        """All rows (the last one per key), as a pyarrow Table."""
        tables = []
        for f in self._files():
            try:
                tables.append(_read(f))
            except Exception as exc:  # noqa: BLE001 - a damaged file must not hide the others
                raise ValueError(f"{f}: not a readable row file ({exc}); move it away and "
                                 f"re-run with --resume") from None
        table = _concat(tables)
        if table.num_rows == 0:
            return table
        keys = list(zip(*(table.column(k).to_pylist() for k in KEY)))
        last = {k: i for i, k in enumerate(keys)}
        if len(last) == len(keys):
            return table
        return table.take(sorted(last.values()))

    def read_rows(self) -> list[dict[str, Any]]:
        return self.read_table().to_pylist()

    def done(self) -> dict[tuple[str, str], tuple[str, str]]:
        """(scenario_id, method) -> (status, scenario_hash) of every stored row."""
        table = self.read_table()
        if table.num_rows == 0:
            return {}
        cols = [table.column(c).to_pylist() for c in (*KEY, "status", "scenario_hash")]
        return {(a, b): (c, d) for a, b, c, d in zip(*cols)}

    def compact(self) -> Path | None:
        """Merge the parts into ``rows.parquet``; the parts are removed only after it is in place."""
        _, pq = _pa()
        files = self._parts()
        if not files:
            return self.dir / ROWS_FILE if (self.dir / ROWS_FILE).exists() else None
        table = self.read_table()
        tmp = self.dir / f".{ROWS_FILE}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, self.dir / ROWS_FILE)
        for f in files:
            f.unlink(missing_ok=True)
        return self.dir / ROWS_FILE


def write_rows(out_dir: str | os.PathLike, rows: Iterable[Mapping[str, Any]]) -> None:
    store = RowStore(out_dir)
    for r in rows:
        store.write(r)
