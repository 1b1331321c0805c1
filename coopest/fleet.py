"""The fleet table: per-vehicle state as a struct of arrays with an id → row map (SPEC §2).

Rows are appended when vehicles depart and compacted away when they leave; every column has
one entry per row. Each vehicle also gets a stable integer uid that is never reused, for state
that must outlive row moves (messages in flight).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np


class Fleet:
    """Struct-of-arrays table of the vehicles present."""

    def __init__(self) -> None:
        self.ids: list[str] = []
        self.uid = np.empty(0, dtype=np.int64)
        self.columns: dict[str, np.ndarray] = {}
        self._row: dict[str, int] = {}
        self._next_uid = 0

    def __len__(self) -> int:
        return len(self.ids)

    def __contains__(self, vehicle_id: str) -> bool:
        return vehicle_id in self._row

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def rows(self, vehicle_ids: Iterable[str]) -> np.ndarray:
        """Row index of each id (KeyError for an id that is not in the table)."""
        row = self._row
        return np.fromiter((row[v] for v in vehicle_ids), dtype=np.int64)

    def positions_in(self, index: dict[str, int]) -> np.ndarray:
        """For every row, its vehicle's position in another id → index map (e.g. a SUMO
        observation's id list)."""
        return np.fromiter((index[v] for v in self.ids), dtype=np.int64, count=len(self.ids))

    def add(self, vehicle_ids: Sequence[str], columns: Mapping[str, np.ndarray]) -> np.ndarray:
        """Append vehicles with their initial column values; returns their rows."""
        n = len(vehicle_ids)
        if n == 0:
            return np.empty(0, dtype=np.int64)
        if self.columns and set(columns) != set(self.columns):
            missing = set(self.columns) ^ set(columns)
            raise KeyError(f"fleet columns differ: {sorted(missing)}")
        start = len(self.ids)
        for name, values in columns.items():
            values = np.asarray(values)
            if values.shape != (n,):
                raise ValueError(f"column {name}: expected shape ({n},), got {values.shape}")
            old = self.columns.get(name)
            self.columns[name] = values.copy() if old is None else np.concatenate([old, values])
        self.uid = np.concatenate([self.uid, np.arange(self._next_uid, self._next_uid + n)])
        self._next_uid += n
        for i, v in enumerate(vehicle_ids):
            self._row[v] = start + i
        self.ids.extend(vehicle_ids)
        return np.arange(start, start + n)

    def remove(self, vehicle_ids: Iterable[str]) -> None:
        """Drop vehicles; the remaining rows keep their order."""
        gone = [self._row[v] for v in vehicle_ids if v in self._row]
        if not gone:
            return
        keep = np.ones(len(self.ids), dtype=bool)
        keep[gone] = False
        for name, values in self.columns.items():
            self.columns[name] = values[keep]
        self.uid = self.uid[keep]
        self.ids = [v for v, k in zip(self.ids, keep, strict=True) if k]
        self._row = {v: i for i, v in enumerate(self.ids)}
