"""Fleet table bookkeeping and the streaming recorder, read back with pandas."""

from typing import NamedTuple

import numpy as np
import pandas as pd
import pytest

from coopest.fleet import Admission, Fleet, FleetRows, append_rows, put_rows, take_rows
from coopest.recording import NETWORK_SCHEMA, RunFolder, TableWriter


class _Rows(NamedTuple):
    x: np.ndarray
    flag: np.ndarray


def _rows(*x: float) -> FleetRows:
    table = _Rows(np.array(x, dtype=float), np.array([v > 2 for v in x]))
    return FleetRows(onboard=table, faults=table, cooperation=_Rows(-table.x, table.flag))


def test_fleet_add_remove_keeps_every_role_table_aligned():
    fleet = Fleet(_rows())
    fleet.add(["a", "b", "c"], _rows(1.0, 2.0, 3.0))
    fleet.add(["d"], _rows(4.0))
    fleet.remove(["b", "zz"])
    assert fleet.ids == ["a", "c", "d"]
    assert fleet.onboard.x.tolist() == [1.0, 3.0, 4.0]
    assert fleet.cooperation.x.tolist() == [-1.0, -3.0, -4.0]
    assert fleet.faults.flag.tolist() == [False, True, True]
    assert fleet.uid.tolist() == [0, 2, 3]  # uids are stable and never reused
    fleet.add(["b"], _rows(5.0))
    assert fleet.uid[-1] == 4
    assert fleet.row_of(["d", "a"]).tolist() == [2, 0]
    assert fleet.positions_in({"a": 7, "c": 8, "d": 9, "b": 10}).tolist() == [7, 8, 9, 10]
    with pytest.raises(ValueError, match="onboard"):
        fleet.add(["e"], FleetRows(_rows().onboard, *_rows(1.0)[1:]))


def test_row_tables_take_put_and_append():
    table = _Rows(np.arange(4.0), np.zeros(4, dtype=bool))
    part = take_rows(table, np.array([1, 3]))
    part.x[:] = [10.0, 30.0]
    put_rows(table, np.array([1, 3]), part)
    assert table.x.tolist() == [0.0, 10.0, 2.0, 30.0]
    longer = append_rows(table, _Rows(np.array([7.0]), np.array([True])))
    assert longer.x.tolist() == [0.0, 10.0, 2.0, 30.0, 7.0] and longer.flag.tolist()[-1]


def test_admission_depends_on_seed_and_id_only():
    """A vehicle's role is a hash of (seed, id): the same whatever the order of departures."""
    ids = [f"veh{i}" for i in range(400)]
    first = Admission(seed=3, penetration=0.4).joining(ids, Fleet(_rows()))
    shuffled = list(np.random.default_rng(0).permutation(ids))
    second = Admission(seed=3, penetration=0.4).joining(shuffled, Fleet(_rows()))
    assert set(first) == set(second) and 0.3 < len(first) / len(ids) < 0.5
    assert set(Admission(seed=4, penetration=0.4).joining(ids, Fleet(_rows()))) != set(first)
    assert Admission(seed=3, penetration=0.0, always=["veh7"]).joining(ids, Fleet(_rows())) == [
        "veh7"
    ]


def test_table_writer_streams_row_groups_and_reads_back(tmp_path):
    w = TableWriter(tmp_path, "network", NETWORK_SCHEMA, "both", rows_per_group=10)
    for k in range(25):
        w.append(
            {
                "t": k * 0.1,
                "vehicles": 3,
                "links_in_range": 2,
                "delivered": 2,
                "dropped": 0,
                "components": 1,
                "mean_degree": 1.5,
                "min_degree": 1,
                "disagreement": 0.01 * k,
                "late": 0,
                "expired": 0,
                "received": 2,
                "used_links": 2,
                "min_self_weight": 0.5,
            }
        )
    w.close()
    import pyarrow.parquet as pq

    assert pq.ParquetFile(tmp_path / "network.parquet").metadata.num_row_groups >= 2
    df = pd.read_parquet(tmp_path / "network.parquet")
    csv = pd.read_csv(tmp_path / "network.csv")
    assert len(df) == len(csv) == 25
    np.testing.assert_allclose(df["disagreement"], csv["disagreement"])
    assert list(df.columns) == NETWORK_SCHEMA.names


def test_run_folder_appears_only_when_published(tmp_path):
    dest = tmp_path / "runs" / "r1"
    with pytest.raises(RuntimeError), RunFolder(dest) as folder:
        folder.table("network", NETWORK_SCHEMA, "parquet")
        raise RuntimeError("crash mid-run")
    assert not dest.exists()
    assert list((tmp_path / "runs").iterdir()) == []
    with RunFolder(dest) as folder:
        folder.table("network", NETWORK_SCHEMA, "parquet")
        folder.publish()
    assert (dest / "network.parquet").is_file()
    assert pd.read_parquet(dest / "network.parquet").empty


def test_one_row_appends_are_flushed_in_bounded_groups(tmp_path):
    """Memory must not grow with duration: one-row appends are written every 512 batches."""
    import pyarrow.parquet as pq

    w = TableWriter(tmp_path, "network", NETWORK_SCHEMA, "parquet")
    row = {f.name: 1 for f in NETWORK_SCHEMA}
    for _ in range(1100):
        w.append(row)
        assert len(w._rows) + len(w._pending) < 512
    w.close()
    meta = pq.ParquetFile(tmp_path / "network.parquet").metadata
    assert meta.num_rows == 1100 and meta.num_row_groups == 3


def test_one_row_and_batch_appends_keep_their_order_values_and_row_groups(tmp_path):
    """One-row appends wait as Python values and batches as Arrow: read back, the table is
    every append in order (NaN and None as nulls, numpy scalars as their values), and a row
    group closes at batches_per_group appends or rows_per_group rows, counting a row as one."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = pa.schema([("t", pa.float64()), ("name", pa.string()), ("flag", pa.bool_()),
                        ("count", pa.int64())])  # fmt: skip
    w = TableWriter(tmp_path, "mixed", schema, "both", rows_per_group=6, batches_per_group=3)
    rows = [
        {"t": 0.0, "name": "a", "flag": True, "count": 1},
        {"t": np.float64(np.nan), "name": None, "flag": np.bool_(False), "count": np.int64(2)},
        {"t": 0.2, "name": "c", "flag": False, "count": 3},  # 3 appends: group of 3
        {"t": np.arange(3) + 1.0, "name": np.array(["d", "e", "f"], dtype=object),
         "flag": np.array([True, False, True]), "count": 4},  # a batch, scalar broadcast
        {"t": np.empty(0), "name": np.empty(0, dtype=object), "flag": np.empty(0, dtype=bool),
         "count": np.empty(0, dtype=np.int64)},  # nothing: not an append
        {"t": 5.0, "name": "g", "flag": True, "count": 5},
        {"t": 6.0, "name": "h", "flag": False, "count": 6},  # 3 appends: group of 5
        {"t": 7.0, "name": "i", "flag": True, "count": 7},
        {"t": np.array([8.0, 9.0, 10.0, 11.0, 12.0]), "name": np.array(list("jklmn"), dtype=object),
         "flag": np.zeros(5, dtype=bool), "count": np.arange(8, 13)},  # 6 rows: group of 6
        {"t": 13.0, "name": "o", "flag": True, "count": 13},  # closed: group of 1
    ]  # fmt: skip
    for row in rows:
        w.append(row)
    w.close()
    expected = pd.DataFrame(
        {
            "t": [0.0, np.nan, 0.2, 1.0, 2.0, 3.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0],
            "name": [*"a", None, *"cdefghijklmno"],
            "flag": [True, False, False, True, False, True, True, False, True, *[False] * 5, True],
            "count": [1, 2, 3, 4, 4, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13],
        }
    )
    parquet = pq.ParquetFile(tmp_path / "mixed.parquet")
    sizes = [parquet.metadata.row_group(i).num_rows for i in range(parquet.num_row_groups)]
    assert sizes == [3, 5, 6, 1]
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "mixed.parquet"), expected)
    csv = pd.read_csv(tmp_path / "mixed.csv")
    pd.testing.assert_frame_equal(csv, expected)
