"""Run output: ``results.parquet`` written as the run goes, optional CSV, ``run.json``.

One row per tick k (t = k * dt): the sensor frame sent at tick k (plant
outputs at t, reference trajectory at t), the commands the controller
returned for it (applied over [t, t + dt)) and the controller's diagnostics.
Columns: ``tick``, ``time``, then the signals; each field's Parquet metadata
holds its ``unit`` and ``description``. Rows are buffered and written one row
group at a time, so a run that stops part-way keeps every completed tick
(``ResultRecorder``, the loop observer, closes the file when the loop ends).

A row group is handed to Arrow without per-column conversion (``pa.array`` of
a NumPy array costs ~35 us per column, ``from_buffers`` ~2 us) and written
without dictionary encoding (float signals rarely repeat; it doubled the write
time of a 160-column row group): about 1-4 us per tick instead of ~20.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from controller.signals import Signal


class ResultWriter:
    def __init__(self, out_dir: Path, columns: Sequence[Signal], dt: float,
                 row_group_ticks: int = 1000, csv: bool = False):
        self.out_dir = Path(out_dir)
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.columns = tuple(columns)
        self.dt = dt
        self.rows_written = 0
        self._buffer = np.empty((row_group_ticks, len(self.columns)))
        self._ticks = np.empty(row_group_ticks, dtype=np.int64)
        self._filled = 0
        self.schema = _schema(self.columns)
        self._parquet = pq.ParquetWriter(self.out_dir / "results.parquet", self.schema,
                                         use_dictionary=False)
        self._csv = open(self.out_dir / "results.csv", "w") if csv else None
        if self._csv:
            header = ["tick", "time[s]"] + [f"{c.name}[{c.unit}]" for c in self.columns]
            self._csv.write(",".join(header) + "\n")

    def append(self, tick: int, row: np.ndarray) -> None:
        self._ticks[self._filled] = tick
        self._buffer[self._filled] = row
        self._filled += 1
        if self._filled == len(self._ticks):
            self.flush()

    def flush(self) -> None:
        if not self._filled:
            return
        ticks, rows = self._ticks[:self._filled], self._buffer[:self._filled]
        columns = [ticks, ticks * self.dt, *np.ascontiguousarray(rows.T)]
        arrays = [_arrow(column, field.type) for column, field in zip(columns, self.schema)]
        self._parquet.write_table(pa.Table.from_arrays(arrays, schema=self.schema))
        if self._csv:
            for tick, row in zip(ticks, rows):
                self._csv.write(",".join([str(tick), repr(tick * self.dt)] +
                                         [repr(float(v)) for v in row]) + "\n")
            self._csv.flush()
        self.rows_written += self._filled
        self._filled = 0

    def close(self) -> int:
        """Flush and close; the number of rows written."""
        self.flush()
        self._parquet.close()
        if self._csv:
            self._csv.close()
        return self.rows_written


class ResultRecorder:
    """The loop observer that writes the results: a ``ResultWriter`` from the loop's start to
    its end; ``rows`` is the number of rows written once it has ended."""

    def __init__(self, out_dir: Path, row_group_ticks: int = 1000, csv: bool = False):
        self.out_dir, self.row_group_ticks, self.csv = Path(out_dir), row_group_ticks, csv
        self.rows = 0

    def start(self, columns: Sequence[Signal], dt: float, n_ticks: int) -> None:
        self._writer = ResultWriter(self.out_dir, columns, dt, self.row_group_ticks, self.csv)
        self._append = self._writer.append

    def tick(self, tick: int, row: np.ndarray, plant_ns: int, round_trip_ns: int,
             controller_ns: int) -> None:
        self._append(tick, row)

    def end(self, status: str, reason: str, last_tick: int) -> None:
        self.rows = self._writer.close()


def _arrow(values: np.ndarray, kind: pa.DataType) -> pa.Array:
    """A contiguous NumPy column as an Arrow array sharing its memory (no nulls)."""
    return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(values)])


def _schema(columns: Sequence[Signal]) -> pa.Schema:
    fields = [pa.field("tick", pa.int64(), metadata={"unit": "1", "description": "tick k, t = k*dt"}),
              pa.field("time", pa.float64(), metadata={"unit": "s", "description": "simulated time"})]
    fields += [pa.field(c.name, pa.float64(), metadata={"unit": c.unit, "description": c.description})
               for c in columns]
    return pa.schema(fields)


def write_run_json(out_dir: Path, record: dict) -> Path:
    """Write ``run.json`` atomically (a crash never leaves half a file)."""
    path = Path(out_dir) / "run.json"
    partial = path.with_suffix(".json.partial")
    partial.write_text(json.dumps(record, indent=2, sort_keys=True, default=str) + "\n")
    partial.replace(path)
    return path
