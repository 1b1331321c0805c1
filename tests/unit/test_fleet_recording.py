"""Fleet table bookkeeping and the streaming recorder, read back with pandas."""

import numpy as np
import pandas as pd
import pytest

from coopest.fleet import Fleet
from coopest.recording import NETWORK_SCHEMA, RunFolder, TableWriter


def test_fleet_add_remove_keeps_rows_aligned():
    fleet = Fleet()
    fleet.add(["a", "b", "c"], {"x": np.array([1.0, 2.0, 3.0])})
    fleet.add(["d"], {"x": np.array([4.0])})
    fleet.remove(["b", "zz"])
    assert fleet.ids == ["a", "c", "d"]
    assert fleet["x"].tolist() == [1.0, 3.0, 4.0]
    assert fleet.uid.tolist() == [0, 2, 3]  # uids are stable and never reused
    fleet.add(["b"], {"x": np.array([5.0])})
    assert fleet.uid[-1] == 4
    assert fleet.rows(["d", "a"]).tolist() == [2, 0]
    assert fleet.positions_in({"a": 7, "c": 8, "d": 9, "b": 10}).tolist() == [7, 8, 9, 10]
    with pytest.raises(KeyError):
        fleet.add(["e"], {"y": np.array([0.0])})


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
        assert len(w._pending) < 512
    w.close()
    meta = pq.ParquetFile(tmp_path / "network.parquet").metadata
    assert meta.num_rows == 1100 and meta.num_row_groups == 3
