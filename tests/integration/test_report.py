"""`coopest report` on a real run folder and a real sweep folder: valid PNGs, report.md, and
figures that show the tables (the data of every plotted line and bar, read from the artists,
against the same numbers computed here from the run's Parquet tables)."""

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
from scipy import stats

from coopest import report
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


def write_ego_table(folder) -> pd.DataFrame:
    """A synthetic ego.parquet with the columns of docs/results.md (EGO_SCHEMA); returns the
    columns it sets."""
    t = np.round(np.arange(0.1, 10.0, 0.1), 3)
    n = len(t)
    columns = {
        "t": t, "x": 25.0 * t, "y": np.full(n, -4.8), "vx": np.full(n, 25.0), "vy": np.zeros(n),
        "ax_cmd": -np.linspace(0, 2, n), "ay_cmd": np.zeros(n), "ax": -np.linspace(0, 1, n),
        "ay": np.zeros(n), "mu_hat": np.linspace(0.9, 0.2, n), "mu_true": np.where(t < 5, 0.9, 0.1),
        "mu_source": ["cooperative"] * n, "solve_ms": np.full(n, 4.0), "status": ["optimal"] * n,
        "min_gap": np.linspace(60, 12, n), "ttc": np.where(t < 3, np.inf, 20 - t),
        "collision": np.zeros(n, dtype=bool), "hypothesis": ["keep"] * n,
    }  # fmt: skip
    # columns this test does not draw are null (a column added to the schema later included)
    arrays = [columns.get(f.name, pa.nulls(n, f.type)) for f in EGO_SCHEMA]
    pq.write_table(pa.table(arrays, schema=EGO_SCHEMA), folder / "ego.parquet")
    return pd.DataFrame(columns)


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
    """An ego.parquet with the columns of docs/results.md (EGO_SCHEMA) adds the ego figure."""
    write_ego_table(run_folder)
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
    assert (dry["mu_hat"] == 0.8).all()  # the dry source is the fixed dry-road value (model.md §8)


# ------------------------------------------------------------------ what the figures show


def plotted(ax) -> list[np.ndarray]:
    """The (x, y) data of every line of an axes, as (n, 2) arrays."""
    return [np.asarray(line.get_xydata(), dtype=float) for line in ax.get_lines()]


def shows(ax, x, y) -> bool:
    """Whether a line of `ax` draws exactly these points (NaN where the table has NaN)."""
    expected = np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])
    return any(
        xy.shape == expected.shape and np.allclose(xy, expected, rtol=1e-12, atol=0, equal_nan=True)
        for xy in plotted(ax)
    )


def estimating_rows(folder) -> pd.DataFrame:
    """The rows of vehicles that estimate (role connected or ego), by vehicle and t."""
    vehicles = pd.read_parquet(folder / "vehicles.parquet")
    rows = vehicles[vehicles["role"] != "unconnected"]
    return rows.sort_values(["vehicle", "t"], kind="stable").reset_index(drop=True)


def test_run_figures_plot_the_recorded_estimates_errors_and_network(run_folder, drawn):
    """estimates.png (paper Fig. 4), agent.png (5a), je.png (5b) and network.png draw the
    vehicles and network tables: each agent's θ̂ and θ*, the fleet average, the left Riemann
    sums Je(t) = Σ|θ̂ − θ*|·Δt (paper eq. 36) and the per-round network statistics."""
    report.write_report(run_folder)
    assert set(drawn) == {"estimates.png", "agent.png", "je.png", "network.png", "map.png",
                          "warnings.png"}  # fmt: skip
    rows = estimating_rows(run_folder)
    dt = 0.5  # record.interval_s of the sweep
    per_vehicle = rows.groupby("vehicle").agg(n=("t", "size"), surfaces=("mu_true", "nunique"))
    # the agents shown: those that saw the most surfaces, then those with the longest record
    rank = pd.Series(list(zip(per_vehicle["surfaces"], per_vehicle["n"], strict=True)),
                     index=per_vehicle.index)  # fmt: skip

    local_ax, coop_ax = drawn["estimates.png"].axes
    shown = [
        line.get_label() for line in coop_ax.get_lines() if not line.get_label().startswith("_")
    ]
    assert len(shown) == min(report.MAX_AGENTS_SHOWN, len(per_vehicle)) == len(set(shown))
    assert min(rank[shown]) >= max(rank.drop(shown), default=(0, 0))
    for v in shown:
        r = rows[rows["vehicle"] == v]
        assert shows(local_ax, r["t"], r["theta_local"]) and shows(coop_ax, r["t"], r["theta_coop"])
        assert shows(local_ax, r["t"], r["theta_true"]) and shows(coop_ax, r["t"], r["theta_true"])

    (agent_ax,) = drawn["agent.png"].axes
    agent = shown[0]
    assert agent in agent_ax.get_title()
    r = rows[rows["vehicle"] == agent]
    average = rows.groupby("t")["theta_local"].mean()
    for column in ("theta_local", "theta_coop", "theta_true"):
        assert shows(agent_ax, r["t"], r[column]), column
    assert shows(agent_ax, average.index, average)

    agent_je, fleet_je = drawn["je.png"].axes
    errors = {
        bank: (rows[f"theta_{bank}"] - rows["theta_true"]).abs() for bank in ("local", "coop")
    }
    for bank, err in errors.items():
        mine = err[rows["vehicle"] == agent]
        assert shows(agent_je, r["t"], mine.cumsum() * dt), bank
        fleet = err.groupby(rows["t"]).mean().sort_index()
        assert shows(fleet_je, fleet.index, fleet.cumsum() * dt), bank

    network = pd.read_parquet(run_folder / "network.parquet")
    counts, degree, links, disagreement = drawn["network.png"].axes[:4]
    t = network["t"]
    assert shows(counts, t, network["vehicles"]) and shows(counts, t, network["components"])
    assert shows(degree, t, network["mean_degree"]) and shows(degree, t, network["min_degree"])
    assert shows(links, t, network["links_in_range"]) and shows(links, t, network["delivered"])
    share_ax = drawn["network.png"].axes[4]  # the twin axis of the delivered share
    assert shows(share_ax, t, network["delivered"] / (network["delivered"] + network["dropped"]))
    d = network["disagreement"]
    assert shows(disagreement, t, d.where(d > 0))


def test_the_ego_figure_plots_the_ego_table(run_folder, drawn):
    ego = write_ego_table(run_folder)
    report.write_report(run_folder)
    trajectory, gap, mu, speed, ttc, accel = drawn["ego.png"].axes
    assert shows(trajectory, ego["x"], ego["y"])
    assert shows(gap, ego["t"], ego["min_gap"])
    assert shows(ttc, ego["t"], ego["ttc"].where(ego["ttc"] <= report.TTC_SHOWN_S))
    assert shows(mu, ego["t"], ego["mu_hat"]) and shows(mu, ego["t"], ego["mu_true"])
    assert shows(speed, ego["t"], ego["vx"])
    assert shows(accel, ego["t"], ego["ax_cmd"]) and shows(accel, ego["t"], ego["ax"])


def test_sweep_figures_plot_the_runs(sweep_folder, tmp_path, drawn):
    """versus_density: the mean over seeds and every seed of each metric at each density;
    error_vs_degree: one marker per run at its mean degree; error_by_surface: the RMSE of μ̂
    on each surface, averaged over seeds, per density. Recomputed from each run's tables."""
    folder = shutil.copytree(sweep_folder, tmp_path / "sweep")
    report.write_report(folder)
    table = pd.read_parquet(folder / "sweep.parquet")
    density = table["fleet.density_veh_per_km"]
    per_run = []
    for run_dir in table["run_dir"]:
        network = pd.read_parquet(folder / run_dir / "network.parquet")
        d = network["disagreement"].to_numpy()
        ok = d[:-1] > 1e-9  # contraction: median ratio of successive disagreements
        per_run.append(
            {
                "mean_degree": network["mean_degree"].mean(),
                "contraction": np.median(d[1:][ok] / d[:-1][ok]),
            }
        )
    data = pd.concat([table, pd.DataFrame(per_run)], axis=1)
    versus = drawn["versus_density_veh_per_km.png"].axes
    metrics = {
        0: ("rmse_mu_local", "rmse_mu_coop"),
        1: ("je_local_mean", "je_coop_mean"),
        3: ("contraction",),
    }
    for panel, columns in metrics.items():
        for column in columns:
            means = data.groupby(density)[column].mean().sort_index()
            assert shows(versus[panel], means.index, means), column
            assert shows(versus[panel], density, data[column]), column  # every seed
    t10 = pd.read_csv(folder / "report_runs.csv")  # the time to within 10 %, as tabled
    for column in ("t10_local_s", "t10_coop_s"):
        means = t10.groupby("fleet.density_veh_per_km")[column].mean().sort_index()
        assert shows(versus[2], means.index, means), column

    (degree_ax,) = drawn["error_vs_degree.png"].axes
    for value in density.unique():
        runs = data[density == value]
        for column in ("rmse_mu_local", "rmse_mu_coop"):
            assert shows(degree_ax, runs["mean_degree"], runs[column]), (value, column)

    surfaces = []
    for run_dir, value in zip(table["run_dir"], density, strict=True):
        rows = estimating_rows(folder / run_dir)
        mu = rows["mu_true"].round(3)
        for bank in ("local", "coop"):
            rmse = ((rows[f"mu_{bank}"] - rows["mu_true"]) ** 2).groupby(mu).mean() ** 0.5
            surfaces += [(str(value), m, bank, e, (mu == m).sum()) for m, e in rmse.items()]
    surfaces = pd.DataFrame(surfaces, columns=["point", "mu", "bank", "rmse", "rows"])
    counts = surfaces[surfaces["bank"] == "local"].groupby("mu")["rows"].sum()
    panels = sorted(counts.index[counts >= report.MIN_SURFACE_SHARE * counts.sum()])
    axes = drawn["error_by_surface.png"].axes
    assert len(axes) == len(panels) >= 2  # dry road and ice
    points = [str(v) for v in dict.fromkeys(density)]
    for ax, mu in zip(axes, panels, strict=True):
        assert f"{mu:g}" in ax.get_title()
        heights = np.array([bar.get_height() for bar in ax.patches])
        expected = [
            surfaces[(surfaces["mu"] == mu) & (surfaces["bank"] == bank)]
            .groupby("point")["rmse"].mean().reindex(points)
            for bank in ("local", "coop")
        ]  # fmt: skip
        np.testing.assert_allclose(heights, np.concatenate(expected), rtol=1e-12)


# ------------------------------------------------------------------ the friction map


def highway_position(edge: str, start_m: float) -> float:
    """Where a cell lies along its carriageway of the built-in highway (sumo_nets/highway:
    edge k covers kilometre k, eastbound driven e0 → e5, westbound w5 → w0)."""
    k = int(edge[1:])
    return 1000.0 * (k if edge.startswith("e") else 5 - k) + start_m


def leads_by_hand(rows: pd.DataFrame) -> list[float]:
    """Each low-friction entry's lead, walking every vehicle's rows (report.py's definition)."""
    leads = []
    for _, r in rows.groupby("vehicle", sort=False):
        t, mu, ahead = r["t"].tolist(), r["mu_true"].tolist(), r["mu_ahead"].tolist()
        since = None  # first row of the unbroken warning up to the previous row
        for k in range(len(t)):
            if k and mu[k - 1] >= 0.5 and mu[k] <= 0.3:
                leads.append(t[k] - since if since is not None else 0.0)
            warns = ahead[k] is not None and not np.isnan(ahead[k]) and ahead[k] <= 0.39
            since = (since if since is not None else t[k]) if warns else None
    return leads


def test_a_map_run_report_draws_the_map_against_the_truth_and_the_warnings(run_folder, drawn):
    """map.png: per carriageway the union map's μ̂ and μ_true (mean over the lanes) of every
    map row time at each cell's place on the road; the warnings' numbers of report.md equal
    the summary's and those recomputed here from the recorded rows."""
    report.write_report(run_folder)
    text = check_report(
        run_folder, {"estimates.png", "agent.png", "je.png", "network.png", "map.png",
                     "warnings.png"},
    )  # fmt: skip
    cells = pd.read_parquet(run_folder / "map.parquet")
    cells["x"] = [
        highway_position(e, s) for e, s in zip(cells["edge"], cells["start_m"], strict=True)
    ]
    cells["east"] = cells["edge"].str.startswith("e")
    meshes = [ax for ax in drawn["map.png"].axes if ax.get_label() != "<colorbar>"]
    assert len(meshes) == 2 * cells["east"].nunique()  # μ̂ and the truth per carriageway
    times = np.sort(cells["t"].unique())
    for ax in meshes:
        east = "e0" in ax.get_title()
        column = "mu_true" if ax.get_title().startswith("μ_true") else "mu_union"
        own = cells[cells["east"] == east]
        expected = own.groupby(["x", "t"])[column].mean().unstack("t").reindex(columns=times)
        mesh = ax.collections[0]
        corners = mesh.get_coordinates()  # (rows + 1, columns + 1, 2): time, place
        np.testing.assert_allclose(corners[0, 1:, 0], times)  # each map row up to its time
        drawn_values = np.ma.filled(mesh.get_array().astype(float), np.nan)
        drawn_values = drawn_values.reshape(corners.shape[0] - 1, len(times))
        x = np.sort(own["x"].unique())
        rows = np.searchsorted(corners[:, 0, 1], x)
        np.testing.assert_allclose(corners[rows, 0, 1], x)  # a picture row starts at each cell
        np.testing.assert_allclose(drawn_values[rows], expected.loc[x].to_numpy(), rtol=1e-12)
        assert np.isnan(np.delete(drawn_values, rows, axis=0)).all()  # gaps: nothing known
        assert np.isnan(np.delete(drawn_values, rows, axis=0)).all()  # unknown: not drawn

    summary = pd.read_json(run_folder / "summary.json", typ="series")
    rows = estimating_rows(run_folder)
    leads = np.array(leads_by_hand(rows))
    table = text.split("## The friction map and warnings", 1)[1].split("\n\n")[1]
    numbers = {line.split(" | ")[0].strip("| "): line.split(" | ")[1:] for line in
               table.splitlines()[2:]}  # fmt: skip
    assert numbers["low-friction entries"] == [str(summary["low_mu_entries"]), f"{len(leads)} |"]
    last = cells[cells["t"] == cells["t"].max()]
    rmse = np.sqrt(((last["mu_union"] - last["mu_true"]) ** 2).mean())
    assert numbers["map RMSE of μ̂ at the end [-]"][1] == f"{rmse:.4g} |"
    assert numbers["cells known at the end"] == [str(summary["map_cells_known"]), f"{len(last)} |"]
    assert len(leads) > 0  # vehicles of the last 300 m before the ice drive onto it
    warned = (leads >= 3.0).mean()
    assert numbers["warned share (lead ≥ 3 s)"][1] == f"{warned:.4g} |"
    assert numbers["median lead [s]"][1] == f"{np.median(leads):.4g} |"
    (hist, _) = drawn["warnings.png"].axes
    assert sum(bar.get_height() for bar in hist.patches) == len(leads)
    low = rows[rows["mu_true"] <= 0.3]
    over = (low["mu_coop"] > 1.1 * low["mu_true"]).mean()
    assert numbers["overestimate share on μ ≤ 0.3 (μ̂_coop > 1.1·μ)"][1] == f"{over:.4g} |"


def test_a_sweep_report_gives_warn_ahead_with_intervals_over_seeds(sweep_folder, tmp_path, drawn):
    """The warn-ahead table and figure of a sweep: per density the mean and the Student t
    95 % interval over seeds of the summaries' warned share, lead and overestimate share."""
    folder = shutil.copytree(sweep_folder, tmp_path / "sweep")
    report.write_report(folder)
    text = check_report(folder, {"warn_versus_density_veh_per_km.png"})
    table = pd.read_parquet(folder / "sweep.parquet")
    section = text.split("## Warn-ahead and the error on low friction", 1)[1].split("\n\n")[1]
    lines = {line.split(" | ")[0].strip("| "): line for line in section.splitlines()[2:]}
    ax_share, ax_lead, ax_over, _ = drawn["warn_versus_density_veh_per_km.png"].axes
    for column, ax in (("warned_share", ax_share), ("warn_lead_s_median", ax_lead),
                       ("overestimate_share_low_mu", ax_over)):  # fmt: skip
        by_density = table.groupby("fleet.density_veh_per_km")[column]
        means = by_density.mean().sort_index()
        assert shows(ax, means.index, means), column
        for density, values in by_density:
            values = values.dropna().to_numpy()
            if len(values) < 2:
                continue
            half = stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / np.sqrt(len(values))
            cell = f"{values.mean():.3g} [{values.mean() - half:.3g}, {values.mean() + half:.3g}]"
            assert cell in lines[str(density)], (column, density)
            segments = [seg for c in ax.collections for seg in c.get_segments()]
            bars = [seg for seg in segments if np.allclose(seg[:, 0], density)]
            assert any(np.allclose(sorted([seg[0][1], seg[1][1]]),
                                   [values.mean() - half, values.mean() + half])
                       for seg in bars), (column, density)  # fmt: skip


def test_directions_follow_the_edge_most_vehicles_drove_on_to():
    """A fork (a → b for three vehicles, a → c for one) puts b after a and c on its own; a ring
    (r0 → r1 → r2 → r0) is one chain; junction lanes are no edge of a chain."""
    drives = {"x": ["a_0", ":j_0", "b_1"], "y": ["a_1", "b_0"], "z": ["a_0", "b_0"],
              "w": ["a_2", "c_0"], "u": ["r0_0", "r1_0", "r2_0", "r0_0"]}  # fmt: skip
    vehicles = pd.DataFrame(
        [(v, float(t), lane) for v, lanes in drives.items() for t, lane in enumerate(lanes)],
        columns=["vehicle", "t", "lane"],
    )
    chains = report.road_directions(vehicles, ["a", "b", "c", "r0", "r1", "r2"])
    assert chains == [["a", "b"], ["c"], ["r0", "r1", "r2"]]
