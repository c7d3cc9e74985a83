"""Recorded co-simulation results: a time vector, named columns and metadata.

Columns are named ``"instance.variable"``. The binary format is ``.npz`` (full float64
precision) with the metadata stored as a JSON string; ``.csv`` is for people and other tools.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np


class Results:
    """Time series of a co-simulation.

    Args:
        time: Communication points, shape ``(n,)``, in s.
        columns: Column names ``"instance.variable"``, one per column of ``data``.
        data: Values, shape ``(n, len(columns))``, float64, in the variables' SI units.
        meta: Master settings and run information (JSON-able).
    """

    def __init__(self, time: np.ndarray, columns: Sequence[str], data: np.ndarray,
                 meta: dict[str, Any] | None = None) -> None:
        self.time = np.asarray(time, dtype=np.float64)
        self.columns = list(columns)
        self.data = np.asarray(data, dtype=np.float64).reshape(len(self.time), len(self.columns))
        self.meta: dict[str, Any] = dict(meta or {})
        self._index = {c: i for i, c in enumerate(self.columns)}

    def __len__(self) -> int:
        return len(self.time)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``"instance.variable"`` (or ``"time"``) as a 1-D array."""
        if name == "time":
            return self.time
        try:
            return self.data[:, self._index[name]]
        except KeyError:
            raise KeyError(f"no column {name!r} in the results; columns: "
                           f"{', '.join(self.columns)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self.columns)

    def find(self, variable: str) -> list[str]:
        """Columns of variable ``variable`` in any instance, e.g. ``find("x_load")``."""
        return [c for c in self.columns if c.split(".", 1)[-1] == variable]

    def column_of(self, variable: str) -> str | None:
        """The single column holding ``variable`` (first instance by name), or None."""
        found = sorted(self.find(variable))
        return found[0] if found else None

    # -- files ----------------------------------------------------------------------------

    def to_csv(self, path: Path | str) -> Path:
        """Write ``time`` and every column as CSV (``repr`` precision: round-trips float64)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        table = np.column_stack([self.time, self.data]) if len(self.time) else \
            np.empty((0, 1 + len(self.columns)))
        with path.open("w", newline="") as f:
            csv.writer(f).writerow(["time", *self.columns])
            # repr of a Python float is the shortest text that reads back bit-exact.
            f.writelines(",".join(map(repr, row)) + "\n" for row in table.tolist())
        return path

    def save(self, path: Path | str) -> Path:
        """Write the binary format (``.npz``: time, data, columns, meta as JSON)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            np.savez(f, time=self.time, data=self.data,
                     columns=np.array(self.columns, dtype=str),
                     meta=np.array(json.dumps(self.meta, default=str)))
        return path

    @classmethod
    def load(cls, path: Path | str) -> Results:
        """Read what :meth:`save` wrote."""
        with np.load(Path(path), allow_pickle=False) as z:
            return cls(z["time"], [str(c) for c in z["columns"]], z["data"],
                       json.loads(str(z["meta"])))

    @classmethod
    def from_csv(cls, path: Path | str, meta: dict[str, Any] | None = None) -> Results:
        """Read a CSV written by :meth:`to_csv` (metadata is not in the CSV)."""
        with Path(path).open(newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        arr = np.array(body, dtype=np.float64).reshape(len(body), len(header))
        return cls(arr[:, 0], header[1:], arr[:, 1:], meta)
