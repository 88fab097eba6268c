"""Results of a sweep on disk, written as they arrive: nothing computed is lost.

An output folder holds::

    sweep.json            what the results are of: the quantities, the columns, the format
    chunks/part-*.parquet the results, a few rows a file, each written to a temporary
                          file and renamed (a reader never sees half a chunk)
    results.parquet       every variant of the study in design order, merged from the chunks

(``.csv`` instead of ``.parquet`` with the CSV format.)  A row is one variant: its index
in the design, the hash of its model data, its parameter values, ``status`` (``ok``,
``invalid``, ``failed``), ``error``, ``seconds`` of computing, ``shared_matrices`` and
the quantities.  The hash is the variant's identity: a sweep started again over the same
folder computes only the variants whose hash no chunk holds, so an interrupted sweep
loses at most the rows not yet flushed, and a study extended by more values computes only
the new variants.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..fileio import atomic_path
from .study import Study, StudyError

FORMAT_VERSION = "wheelset-sweep/1"
FORMATS = ("parquet", "csv")
MANIFEST = "sweep.json"
CHUNKS = "chunks"
#: Columns of every row before the parameters, and between them and the quantities.
HEAD = ("variant", "hash")
STATUS = ("status", "error", "seconds", "shared_matrices")


def schema(study: Study):
    """The pyarrow schema of a study's rows."""
    import pyarrow as pa

    fields = [pa.field("variant", pa.int64()), pa.field("hash", pa.string())]
    fields += [pa.field(p.name, pa.float64() if p.is_numeric else pa.string())
               for p in study.parameters]
    fields += [pa.field("status", pa.string()), pa.field("error", pa.string()),
               pa.field("seconds", pa.float64()), pa.field("shared_matrices", pa.bool_())]
    fields += [pa.field(c, pa.float64()) for c in study.quantities.columns()]
    return pa.schema(fields)


def manifest(study: Study, fmt: str) -> dict:
    """What makes stored rows reusable: the quantities, the columns and the format."""
    return dict(format_version=FORMAT_VERSION, format=fmt,
                quantities=json.loads(json.dumps(asdict(study.quantities))),
                columns=schema(study).names, study=study.source)


class ResultStore:
    """The chunked result table of one output folder.

    Parameters
    ----------
    folder : Path
        Output folder (created).
    study : Study
    fmt : {"parquet", "csv"}
    chunk_rows : int
        Rows a chunk holds before it is written.
    flush_seconds : float
        A chunk is also written when its oldest row is this old [s].

    Raises
    ------
    StudyError
        When the folder holds results of other quantities or columns.
    """

    def __init__(self, folder: str | Path, study: Study, fmt: str = "parquet",
                 chunk_rows: int = 16, flush_seconds: float = 10.0):
        if fmt not in FORMATS:
            raise ValueError(f"format: expected one of {', '.join(FORMATS)}, found {fmt!r}")
        self.folder = Path(folder)
        self.study = study
        self.fmt = fmt
        self.schema = schema(study)
        self.chunk_rows = chunk_rows
        self.flush_seconds = flush_seconds
        self._rows: list[dict] = []
        self._since = 0.0
        self._written = 0
        wanted = manifest(study, fmt)
        path = self.folder / MANIFEST
        if path.exists():
            stored = json.loads(path.read_text(encoding="utf-8"))
            differ = [k for k in ("format_version", "format", "quantities", "columns")
                      if stored.get(k) != wanted[k]]
            if differ:
                raise StudyError(f"{self.folder}: holds results of another study "
                                 f"({', '.join(differ)} differ from {study.source}'s); "
                                 "choose another output folder (-o) or delete this one")
        else:
            from ..fileio import write_text

            write_text(path, json.dumps(wanted, indent=2) + "\n")
        (self.folder / CHUNKS).mkdir(parents=True, exist_ok=True)

    # ------------------------------------------------------------------ reading
    def chunk_files(self) -> list[Path]:
        return sorted((self.folder / CHUNKS).glob(f"part-*.{self.fmt}"))

    def _read(self, path: Path):
        if self.fmt == "parquet":
            import pyarrow.parquet as pq

            return pq.read_table(path, schema=self.schema)
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.csv as pacsv

        table = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(
            column_types=self.schema, strings_can_be_null=False))
        # CSV has no NaN apart from null: every missing float is a nan written out.
        columns = [pc.fill_null(table[f.name], np.nan) if pa.types.is_floating(f.type)
                   else table[f.name] for f in self.schema]
        return pa.table(columns, schema=self.schema)

    def stored(self):
        """Every stored row (all chunks), as one pyarrow table."""
        import pyarrow as pa

        tables = [self._read(p) for p in self.chunk_files()]
        return pa.concat_tables(tables) if tables else self.schema.empty_table()

    def done(self) -> set[str]:
        """Hashes of the variants that a chunk holds."""
        return set(self.stored()["hash"].to_pylist())

    # ------------------------------------------------------------------ writing
    def add(self, row: dict) -> None:
        """Buffer one row; write a chunk when it is full or old enough."""
        if not self._rows:
            self._since = time.monotonic()
        self._rows.append(row)
        if (len(self._rows) >= self.chunk_rows
                or time.monotonic() - self._since >= self.flush_seconds):
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one chunk (atomically)."""
        if not self._rows:
            return
        import pyarrow as pa

        table = pa.Table.from_pylist(self._rows, schema=self.schema)
        name = f"part-{time.time_ns()}-{os.getpid()}-{self._written:05d}.{self.fmt}"
        self._write(table, self.folder / CHUNKS / name)
        self._written += 1
        self._rows = []

    def _write(self, table, target: Path) -> Path:
        with atomic_path(target) as tmp:
            if self.fmt == "parquet":
                import pyarrow.parquet as pq

                pq.write_table(table, tmp)
            else:
                import pyarrow.csv as pacsv

                pacsv.write_csv(table, tmp)
        return target

    def merge(self, variants) -> tuple[object, Path]:
        """The rows of ``variants`` (in their order, their index in this design) that
        are stored, written to ``results.FORMAT``; returns ``(table, path)``.

        A variant stored twice (two sweeps over one folder at once) keeps its first row.
        """
        import pyarrow as pa

        stored = self.stored()
        first = {}
        for i, h in enumerate(stored["hash"].to_pylist()):
            first.setdefault(h, i)
        rows, index = [], []
        for v in variants:
            if v.hash in first:
                rows.append(first[v.hash])
                index.append(v.index)
        table = stored.take(pa.array(rows, pa.int64())) if rows else stored.slice(0, 0)
        table = table.set_column(0, "variant", pa.array(index, pa.int64()))
        return table, self._write(table, self.folder / f"results.{self.fmt}")


def row(variant, record: dict, study: Study) -> dict:
    """A result record of :func:`wheelset.studies.evaluate.run_variant` as a table row."""
    out = {"variant": variant.index, "hash": variant.hash, **variant.parameters,
           **{k: record[k] for k in STATUS}}
    values = record["values"]
    for column in study.quantities.columns():
        out[column] = values.get(column, np.nan)
    return out

