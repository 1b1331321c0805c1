"""`coopest report` on a real run folder and a real sweep folder: valid PNGs, report.md."""

import re
import shutil
import struct
import subprocess
import sys
import zlib

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from coopest.recording import EGO_SCHEMA
from tests.conftest import ROOT

SWEEP = """
[scenario]
name = "report_sweep"
duration_s = 12.0
net = "highway"

[record]
interval_s = 0.5

[sweep]
seeds = [1, 2]
"fleet.density_veh_per_km" = [4, 8]
"""
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def coopest(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "coopest.cli", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
    )


def check_png(path) -> tuple[int, int]:
    """Parse the whole file: signature, every chunk's CRC, IHDR first, IEND last; returns the
    image size [px]."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    pos, chunks = 8, []
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        assert zlib.crc32(kind + body) == crc, f"{path}: bad CRC in {kind!r}"
        chunks.append((kind, body))
        pos += 12 + length
    assert chunks[0][0] == b"IHDR" and chunks[-1][0] == b"IEND", path
    idat = b"".join(body for kind, body in chunks if kind == b"IDAT")
    width, height = struct.unpack(">II", chunks[0][1][:8])
    assert len(zlib.decompress(idat)) > width * height  # the image data is complete
    return width, height


def check_report(folder, expected_pngs: set[str]) -> str:
    """report.md references exactly the PNGs written, each valid and not blank."""
    text = (folder / "report.md").read_text()
    referenced = set(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", text))
    written = {p.name for p in folder.glob("*.png")}
    assert referenced == written
    assert expected_pngs <= written
    for name in written:
        width, height = check_png(folder / name)
        assert width >= 400 and height >= 300
        assert (folder / name).stat().st_size > 10_000  # lines and text, not an empty canvas
    return text


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    base = tmp_path_factory.mktemp("report")
    (base / "sweep.toml").write_text(SWEEP)
    out = base / "sweep"
    proc = coopest("sweep", str(base / "sweep.toml"), "--out", str(out), "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture
def run_folder(sweep_folder, tmp_path):
    """A copy of one run folder of the sweep (the report writes into the folder)."""
    return shutil.copytree(sweep_folder / "runs" / "p001-seed1", tmp_path / "run")


def test_report_on_a_run(run_folder):
    proc = coopest("report", str(run_folder))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"report: {run_folder / 'report.md'}"
    text = check_report(run_folder, {"estimates.png", "agent.png", "je.png", "network.png"})
    assert "ego.png" not in text  # the run has no ego
    summary = pd.read_json(run_folder / "summary.json", typ="series")
    assert f"{summary['je_coop_mean']:.4g}" in text and f"{summary['rmse_mu_local']:.4g}" in text
    assert "μ_true" in text and "| 0.1 |" in text  # error on the icy kilometre is listed


def test_report_shows_the_ego_when_the_run_has_one(run_folder):
    """An ego.parquet with the contract's columns (EGO_SCHEMA) adds the ego figure."""
    t = np.round(np.arange(0.1, 10.0, 0.1), 3)
    n = len(t)
    columns = {
        "t": t, "x": 25.0 * t, "y": np.full(n, -4.8), "vx": np.full(n, 25.0), "vy": np.zeros(n),
        "ax_cmd": -np.linspace(0, 2, n), "ay_cmd": np.zeros(n), "ax": -np.linspace(0, 1, n),
        "ay": np.zeros(n), "mu_hat": np.linspace(0.9, 0.2, n), "mu_true": np.where(t < 5, 0.9, 0.1),
        "mu_source": ["cooperative"] * n, "solve_ms": np.full(n, 4.0), "status": ["optimal"] * n,
        "min_gap": np.linspace(60, 12, n), "ttc": np.where(t < 3, np.inf, 20 - t),
        "collision": np.zeros(n, dtype=bool),
    }  # fmt: skip
    pq.write_table(pa.table(columns, schema=EGO_SCHEMA), run_folder / "ego.parquet")
    proc = coopest("report", str(run_folder))
    assert proc.returncode == 0, proc.stderr
    text = check_report(run_folder, {"ego.png"})
    assert "MPC status optimal 99" in text


def test_report_on_a_sweep(sweep_folder):
    proc = coopest("report", str(sweep_folder))
    assert proc.returncode == 0, proc.stderr
    pngs = {"versus_density_veh_per_km.png", "error_vs_degree.png", "error_by_surface.png"}
    text = check_report(sweep_folder, pngs)
    assert "4 runs, 4 ok, 0 failed" in text
    runs = pd.read_csv(sweep_folder / "report_runs.csv")
    assert len(runs) == 4 and runs["mean_degree"].gt(0).all()
    # denser traffic, more neighbours: the degree the figure plots comes from the runs
    by_density = runs.groupby("fleet.density_veh_per_km")["mean_degree"].mean()
    assert by_density.loc[8] > by_density.loc[4]


def test_report_on_something_else_is_bad_input(tmp_path):
    proc = coopest("report", str(tmp_path))
    assert proc.returncode == 2
    assert str(tmp_path) in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_sweep_over_mu_sources_gets_the_mu_source_table(tmp_path):
    """The icy-obstacle study, short, over two μ̂ sources: one table row per source, with the
    ego's figures from its own table."""
    out = tmp_path / "sources"
    proc = coopest(
        "sweep", str(ROOT / "experiments" / "icy_obstacle.toml"), "--out", str(out), "--quiet",
        "--set", "scenario.duration_s=8", "--set", "sweep.seeds=[1]",
        "--set", 'sweep."mpc.mu_source"=["dry", "cooperative"]',
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    proc = coopest("report", str(out))
    assert proc.returncode == 0, proc.stderr
    text = (out / "report.md").read_text()
    table = text.split("## μ-source comparison", 1)[1].split("\n\n")[1].splitlines()
    assert [row.split(" | ")[0] for row in table[2:]] == ["| dry", "| cooperative"]
    runs = pd.read_csv(out / "report_runs.csv").set_index("mpc.mu_source")
    for source in ("dry", "cooperative"):
        ego = pd.read_parquet(out / runs.loc[source, "run_dir"] / "ego.parquet")
        assert (ego["mu_source"] == source).all()
        rmse = np.sqrt(((ego["mu_hat"] - ego["mu_true"]) ** 2).mean())
        assert runs.loc[source, "ego_rmse_mu_hat"] == pytest.approx(rmse)
        assert runs.loc[source, "ego_collided"] == float(ego["collision"].any())
    dry = pd.read_parquet(out / runs.loc["dry", "run_dir"] / "ego.parquet")
    assert (dry["mu_hat"] == 0.8).all()  # the dry source is the fixed dry-road value (SPEC §8)
