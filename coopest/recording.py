"""Run folders: streaming Parquet/CSV tables, metadata, summary; atomic publication.

The :class:`Recorder` only observes the simulation (the loop's snapshots). Tables are written
in row groups as the run goes (bounded memory whatever the duration); the folder is built under
a temporary name next to its destination and renamed into place only when complete (no
half-written folder). Every file and column is described in docs/results.md.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from coopest.physics.sensors import FAULT_KINDS
from coopest.snapshot import StepSnapshot
from coopest.traffic import Conflicts

if TYPE_CHECKING:
    from coopest.config import Experiment

ROLE_EGO, ROLE_CONNECTED, ROLE_UNCONNECTED = "ego", "connected", "unconnected"

# The columns other tools depend on (docs/results.md) with their Arrow types.
VEHICLES_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("vehicle", pa.string()),
        ("role", pa.string()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("speed", pa.float64()),
        ("accel", pa.float64()),
        ("lane", pa.string()),
        ("mu_true", pa.float64()),
        ("theta_true", pa.float64()),
        ("theta_local", pa.float64()),
        ("theta_coop", pa.float64()),
        ("mu_local", pa.float64()),
        ("mu_coop", pa.float64()),
        ("degree", pa.int32()),
        ("mu_local_sd", pa.float64()),
        ("mu_coop_sd", pa.float64()),
        ("mu_ahead", pa.float64()),
        ("ahead_m", pa.float64()),
        ("fault", pa.string()),
        ("advised", pa.bool_()),
    ]
)
COLLISIONS_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("collider", pa.string()),
        ("victim", pa.string()),
        ("collider_type", pa.string()),
        ("victim_type", pa.string()),
        ("collider_speed", pa.float64()),
        ("victim_speed", pa.float64()),
        ("kind", pa.string()),
        ("junction", pa.bool_()),
        ("lane", pa.string()),
        ("pos", pa.float64()),
        ("mu_true", pa.float64()),
    ]
)
CONFLICTS_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("vehicle", pa.string()),
        ("foe", pa.string()),
        ("measure", pa.string()),
        ("value", pa.float64()),
        ("edge", pa.string()),
        ("lane", pa.string()),
        ("x", pa.float64()),
        ("y", pa.float64()),
    ]
)
MAP_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("cell", pa.string()),
        ("edge", pa.string()),
        ("lane", pa.int32()),
        ("start_m", pa.float64()),
        ("end_m", pa.float64()),
        ("mu_true", pa.float64()),
        ("holders", pa.int32()),
        ("mu_median", pa.float64()),
        ("mu_min", pa.float64()),
        ("mu_max", pa.float64()),
        ("mu_union", pa.float64()),
        ("sd_union", pa.float64()),
        ("sources", pa.int32()),
        ("age_s", pa.float64()),
    ]
)
NETWORK_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("vehicles", pa.int32()),
        ("links_in_range", pa.int64()),
        ("delivered", pa.int64()),
        ("dropped", pa.int64()),
        ("components", pa.int32()),
        ("mean_degree", pa.float64()),
        ("min_degree", pa.int32()),
        ("disagreement", pa.float64()),
        ("late", pa.int64()),
        ("expired", pa.int64()),
        ("received", pa.int64()),
        ("used_links", pa.int64()),
        ("min_self_weight", pa.float64()),
    ]
)
EGO_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("vx", pa.float64()),
        ("vy", pa.float64()),
        ("ax_cmd", pa.float64()),
        ("ay_cmd", pa.float64()),
        ("ax", pa.float64()),
        ("ay", pa.float64()),
        ("mu_hat", pa.float64()),
        ("mu_true", pa.float64()),
        ("mu_source", pa.string()),
        ("solve_ms", pa.float64()),
        ("status", pa.string()),
        ("min_gap", pa.float64()),
        ("ttc", pa.float64()),
        ("collision", pa.bool_()),
        ("hypothesis", pa.string()),
    ]
)
EDGES_SCHEMA = pa.schema(
    [
        ("t", pa.float64()),
        ("src", pa.string()),
        ("dst", pa.string()),
        ("distance", pa.float64()),
        ("delivered", pa.bool_()),
    ]
)


def sim_time(t: float) -> float:
    """Simulated time rounded to the millisecond, the join key of every table (docs/results.md)."""
    return round(t, 3)


class TableWriter:
    """Appends column batches to a Parquet file (and optionally a CSV) in row groups.

    A row group is written when `rows_per_group` rows or `batches_per_group` appends are
    pending, whichever comes first: each pending batch holds Arrow buffers of its own, so a
    table that gets one row per append (the network table) must not wait for 65536 of them.
    An append of one row (every value a scalar) is kept as Python values until the next batch
    or the row group: converting each such row to Arrow on its own costs more than the rest of
    a small fleet's step.
    """

    def __init__(
        self,
        folder: Path,
        name: str,
        schema: pa.Schema,
        fmt: str,
        rows_per_group: int = 65536,
        batches_per_group: int = 512,
    ):
        self.schema = schema
        self.rows_per_group = rows_per_group
        self.batches_per_group = batches_per_group
        self._pending: list[pa.RecordBatch] = []
        self._rows: list[list[Any]] = []  # one-row appends since the last batch, schema order
        self._appends = 0  # appends pending (batches and rows)
        self._pending_rows = 0
        self._parquet = (
            pq.ParquetWriter(folder / f"{name}.parquet", schema, compression="zstd")
            if fmt in ("parquet", "both")
            else None
        )
        self._csv = (
            pacsv.CSVWriter(folder / f"{name}.csv", schema) if fmt in ("csv", "both") else None
        )

    def append(self, columns: Mapping[str, Any]) -> None:
        """Add rows; `columns` maps every schema field to an array (or a scalar broadcast)."""
        values = [columns[f.name] for f in self.schema]
        n = max((np.size(v) for v in values if np.ndim(v) > 0), default=None)
        if n is None:  # one row
            self._rows.append(values)
            rows = 1
        else:
            self._convert_rows()
            batch = self._batch([v if np.ndim(v) > 0 else [v] * n for v in values])
            if not batch.num_rows:
                return
            self._pending.append(batch)
            rows = batch.num_rows
        self._appends += 1
        self._pending_rows += rows
        if self._pending_rows >= self.rows_per_group or self._appends >= self.batches_per_group:
            self.flush()

    def _batch(self, columns: list[Any]) -> pa.RecordBatch:
        """A batch of the schema's columns, in its order (NaN and None as nulls)."""
        arrays = [pa.array(v, type=f.type, from_pandas=True)
                  for f, v in zip(self.schema, columns, strict=True)]  # fmt: skip
        return pa.RecordBatch.from_arrays(arrays, schema=self.schema)

    def _convert_rows(self) -> None:
        """The one-row appends kept as Python values become one batch, in their place."""
        if self._rows:
            self._pending.append(self._batch([list(v) for v in zip(*self._rows, strict=True)]))
            self._rows.clear()

    def flush(self) -> None:
        self._convert_rows()
        if not self._pending:
            return
        table = pa.Table.from_batches(self._pending, schema=self.schema)
        if self._parquet is not None:
            self._parquet.write_table(table)
        if self._csv is not None:
            self._csv.write_table(table)
        self._pending.clear()
        self._appends = 0
        self._pending_rows = 0

    def close(self) -> None:
        self.flush()
        if self._parquet is not None:
            self._parquet.close()
        if self._csv is not None:
            self._csv.close()


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _finite_or_none(value: Any) -> Any:
    """JSON has no NaN/inf: NaN (undefined, e.g. no ego) becomes null; inf stays a string."""
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            return None
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    return value


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    clean = {k: _finite_or_none(v) for k, v in data.items()}
    path.write_text(json.dumps(clean, indent=2, default=_json_default) + "\n", encoding="utf-8")


class Recorder:
    """Observer of the loop: streams the vehicles (every `record.interval_s`), network (every
    beacon round), edges (recorded rounds, when `record.edges`), ego (every MPC step) and
    collisions (as they begin) tables into a run folder; the conflicts table (`record.ssm`)
    when the run has ended."""

    def __init__(self, folder: RunFolder, exp: Experiment):
        fmt = exp.record.format
        self.mu_s = exp.tyre.mu_s
        self.vehicles = folder.table("vehicles", VEHICLES_SCHEMA, fmt)
        self.network = folder.table("network", NETWORK_SCHEMA, fmt)
        self.edges = folder.table("edges", EDGES_SCHEMA, fmt) if exp.record.edges else None
        self.ego = folder.table("ego", EGO_SCHEMA, fmt) if exp.ego.enabled else None
        self.map = folder.table("map", MAP_SCHEMA, fmt) if exp.consensus.scheme == "map" else None
        self.collisions = folder.table("collisions", COLLISIONS_SCHEMA, fmt)
        ssm = exp.record.ssm
        self.conflicts_table = folder.table("conflicts", CONFLICTS_SCHEMA, fmt) if ssm else None

    def observe(self, s: StepSnapshot) -> None:
        t = sim_time(s.t)
        if s.round is not None:
            self.network.append({"t": t, **s.round.stats})
            if s.record and self.edges is not None:
                links = s.round.links
                ids = np.asarray(s.vehicle_ids, dtype=object)
                self.edges.append(
                    {
                        "t": t,
                        "src": ids[links.src],
                        "dst": ids[links.dst],
                        "distance": links.distance,
                        "delivered": links.delivered,
                    }
                )
        if s.ego is not None and self.ego is not None:
            self.ego.append({**vars(s.ego), "t": t})
        if s.map_cells is not None and self.map is not None:
            self.map.append({**s.map_cells, "t": t})
        if s.obs.collisions:
            self._collisions(s, t)
        if s.record:
            self._vehicles(s, t)

    def _collisions(self, s: StepSnapshot, t: float) -> None:
        rows = s.obs.collisions
        self.collisions.append(
            {
                "t": t,
                **{
                    name: np.array([getattr(c, name) for c in rows], dtype=object)
                    for name in ("collider", "victim", "collider_type", "victim_type", "kind")
                },
                "collider_speed": np.array([c.collider_speed for c in rows], dtype=float),
                "victim_speed": np.array([c.victim_speed for c in rows], dtype=float),
                "junction": np.array([c.at_junction for c in rows], dtype=bool),
                "lane": np.array([c.lane for c in rows], dtype=object),
                "pos": np.array([c.pos for c in rows], dtype=float),
                "mu_true": np.array([c.mu_true for c in rows], dtype=float),
            }
        )

    def conflicts(self, conflicts: Conflicts) -> None:
        """SUMO's ssm conflicts of the whole run (known once it has ended)."""
        if self.conflicts_table is not None:
            self.conflicts_table.append({**conflicts._asdict(), "t": np.round(conflicts.t, 3)})

    def _vehicles(self, s: StepSnapshot, t: float) -> None:
        obs, idx = s.obs, s.fleet_rows
        n = len(obs.ids)
        role = np.full(n, ROLE_UNCONNECTED, dtype=object)
        role[idx] = ROLE_CONNECTED
        if s.ego_row is not None:
            role[idx[s.ego_row]] = ROLE_EGO
        theta_local, theta_coop = np.full(n, np.nan), np.full(n, np.nan)
        theta_local[idx], theta_coop[idx] = s.theta_local, s.theta_coop
        sd_local, sd_coop = np.full(n, np.nan), np.full(n, np.nan)
        sd_local[idx], sd_coop[idx] = s.theta_local_sd, s.theta_coop_sd
        degree = np.full(n, -1, dtype=np.int32)
        degree[idx] = s.degree
        mu_ahead, ahead_m = np.full(n, np.nan), np.full(n, np.nan)
        mu_ahead[idx], ahead_m[idx] = s.mu_ahead, s.ahead_m
        fault = np.full(n, None, dtype=object)
        faulty = s.fault > 0
        fault[idx[faulty]] = np.asarray(FAULT_KINDS, dtype=object)[s.fault[faulty]]
        advised = np.zeros(n, dtype=bool)
        advised[idx] = s.advised
        self.vehicles.append(
            {
                "t": t,
                "vehicle": np.asarray(obs.ids, dtype=object),
                "role": role,
                "x": obs.x,
                "y": obs.y,
                "speed": obs.speed,
                "accel": obs.accel,
                "lane": np.asarray(obs.lane_id, dtype=object),
                "mu_true": obs.mu_true,
                "theta_true": self.mu_s / obs.mu_true,
                "theta_local": theta_local,
                "theta_coop": theta_coop,
                "mu_local": self.mu_s / theta_local,
                "mu_coop": self.mu_s / theta_coop,
                "degree": np.where(degree < 0, None, degree),
                "mu_local_sd": self.mu_s * sd_local / theta_local**2,
                "mu_coop_sd": self.mu_s * sd_coop / theta_coop**2,
                "mu_ahead": mu_ahead,
                "ahead_m": ahead_m,
                "fault": fault,
                "advised": advised,
            }
        )


class RunFolder:
    """A run folder under construction: `path` is where it appears once `publish` is called.

    Use as a context manager: on an exception the temporary folder is removed and nothing
    appears at `path`.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path}: results folder exists already")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent))
        self._writers: list[TableWriter] = []

    def table(self, name: str, schema: pa.Schema, fmt: str) -> TableWriter:
        writer = TableWriter(self.tmp, name, schema, fmt)
        self._writers.append(writer)
        return writer

    @property
    def work(self) -> Path:
        """Where the run keeps its working files (SUMO's inputs and logs): inside the
        temporary folder, so that they go with it when the run fails or its process is killed
        (a sweep removes a dead point's temporary folder), and are removed on `publish`."""
        return self.tmp / ".work"

    def publish(self) -> Path:
        for w in self._writers:
            w.close()
        shutil.rmtree(self.work, ignore_errors=True)
        os.replace(self.tmp, self.path)
        return self.path

    def discard(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.discard()
