"""`coopest report DIR`: PNG figures and a report.md for a run folder or a sweep folder.

The only module that imports matplotlib (Agg backend: files only, no display). Metrics follow
model.md §10 and are computed from the recorded tables, so they are sampled at the recording
interval `record.interval_s` (the summary's Je and RMSE are integrated every SUMO step):

- Je_i(t) = ∫₀ᵗ |θ̂_i − θ*_i| dt (paper eq. 36) as a left Riemann sum over the recorded rows;
- time to within 10 %: each connected vehicle's record is cut into stretches of constant μ_true
  (a stretch starts with the vehicle's first row and at every friction change under it); for
  every stretch that starts with |μ̂ − μ_true| > 10 % μ_true, the time from its start to the
  first row within 10 % (a stretch that ends first counts as not converged);
- contraction per round: the median over beacon rounds of the ratio of successive consensus
  disagreements (network table), the empirical ρ of model.md §10 (a `paper` window restart is a
  jump up, outvoted by the contracting rounds of the window);
- error by surface: RMSE of μ̂ over the rows on each distinct μ_true;
- the friction map (model.md §12, `map.parquet`): the road is cut into *directions*, chains of
  edges in the order the vehicles drove them (each edge followed by the edge most vehicles went
  on to; an edge's length is the network's, or where the network is not at hand — a ring built
  at run time, scripted traffic — the largest `end_m` of its known cells); a
  cell's place along its direction is its edge's offset plus its `start_m`, and a cell of the
  picture is the mean over the lanes of the union map's μ̂ (and of μ_true) at each recorded time;
- warnings from the recorded rows: a low-friction entry is a connected vehicle's row on
  μ_true ≤ 0.3 whose previous row was on μ_true ≥ 0.5; its lead is the time from the first of
  the unbroken rows before it with mu_ahead ≤ 0.3·1.3 to the entry (0 without such a row), so
  sampled at `record.interval_s` (the summary's figures are the loop's, every SUMO step);
- over seeds: the mean with its Student t 95 % interval x̄ ± t_{n−1}·s/√n.
- safety versus penetration (a sweep over `fleet.penetration`, model.md §13): lane collisions
  (SUMO's junction-model collisions left out), TTC and DRAC conflicts per million vehicle-km,
  warned share, warning lead, mean speed and mean travel time, each as the mean over seeds
  with its 95 % Student t interval.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from xml.etree import ElementTree

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

from coopest import config
from coopest.errors import BadInput
from coopest.metrics import HIGH_MU, LOW_MU, WARN_FACTOR
from coopest.sim import nets

TOLERANCE = 0.10  # relative band of "converged" (model.md §10: time to within 10 %)
MAX_AGENTS_SHOWN = 10  # vehicles drawn in the per-agent figure (paper Fig. 4)
ICE_TOLERANCE = 0.2  # honest μ̂ on low friction within this share of μ_true (model.md §15)
BANKS = (("local", "local (LSPI)"), ("coop", "cooperative"))
DPI = 110
TTC_SHOWN_S = 20.0  # the ego figure draws the time to collision up to this
MIN_SURFACE_SHARE = 0.01  # surfaces with fewer of the rows (junction lanes) get no panel
# Called with every figure and the path it was saved to, before the figure is closed (the
# tests read what a figure shows from its artists).
FIGURE_HOOKS: list[Callable[[plt.Figure, Path], None]] = []


# ============================================================================ metrics


def _natural_key(name: str) -> list:
    return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", str(name))]


def estimated_rows(vehicles: pd.DataFrame) -> pd.DataFrame:
    """The rows of vehicles that estimate (connected and ego), sorted by vehicle and time."""
    rows = vehicles[vehicles["theta_local"].notna()].copy()
    rows["vehicle"] = rows["vehicle"].astype(str)
    return rows.sort_values(["vehicle", "t"], kind="stable").reset_index(drop=True)


def je_curves(rows: pd.DataFrame, interval_s: float) -> pd.DataFrame:
    """Je(t) per vehicle and bank: columns t, vehicle, je_local, je_coop [s] (paper eq. 36)."""
    out = rows[["t", "vehicle"]].copy()
    for bank, _ in BANKS:
        err = (rows[f"theta_{bank}"] - rows["theta_true"]).abs() * interval_s
        out[f"je_{bank}"] = err.groupby(rows["vehicle"]).cumsum()
    return out


def fleet_je(rows: pd.DataFrame, interval_s: float) -> pd.DataFrame:
    """∫ mean_i |θ̂_i − θ*_i| dt over the vehicles present at each recorded time [s]."""
    frame = pd.DataFrame({"t": rows["t"]})
    for bank, _ in BANKS:
        frame[bank] = (rows[f"theta_{bank}"] - rows["theta_true"]).abs()
    mean = frame.groupby("t").mean().sort_index()
    return (mean * interval_s).cumsum()


def convergence_times(rows: pd.DataFrame, tolerance: float = TOLERANCE) -> pd.DataFrame:
    """One row per stretch of constant μ_true that starts outside the band (module doc):
    vehicle, start [s], mu_true, and t_local, t_coop [s] to within `tolerance` (NaN: never)."""
    if rows.empty:
        return pd.DataFrame(columns=["vehicle", "start", "mu_true", "t_local", "t_coop"])
    mu = rows["mu_true"].to_numpy()
    new_vehicle = rows["vehicle"].ne(rows["vehicle"].shift()).to_numpy()
    changed = np.abs(np.diff(mu, prepend=np.nan)) > 1e-9
    stretch = np.cumsum(new_vehicle | changed | np.isnan(np.diff(mu, prepend=np.nan)))
    frame = pd.DataFrame({"stretch": stretch, "vehicle": rows["vehicle"], "t": rows["t"]})
    frame["mu_true"] = mu
    for bank, _ in BANKS:
        frame[f"in_{bank}"] = (rows[f"mu_{bank}"] - mu).abs() <= tolerance * mu
    groups = frame.groupby("stretch", sort=True)
    start = groups["t"].first()
    out = pd.DataFrame(
        {
            "vehicle": groups["vehicle"].first(),
            "start": start,
            "mu_true": groups["mu_true"].first(),
        }
    )
    for bank, _ in BANKS:
        hit_t = frame["t"].where(frame[f"in_{bank}"])
        out[f"t_{bank}"] = hit_t.groupby(frame["stretch"]).min() - start
        out[f"starts_in_{bank}"] = groups[f"in_{bank}"].first()
    starts_off = ~(out["starts_in_local"] & out["starts_in_coop"])
    out = out[starts_off].drop(columns=["starts_in_local", "starts_in_coop"])
    return out.reset_index(drop=True)


def error_by_surface(rows: pd.DataFrame) -> pd.DataFrame:
    """RMSE of μ̂ (local, coop) and the row count on each distinct μ_true (index)."""
    if rows.empty:  # typed, so that it concatenates with the others without turning them object
        columns = {"rows": pd.Series(dtype=np.int64)}
        columns |= {f"rmse_{bank}": pd.Series(dtype=float) for bank, _ in BANKS}
        return pd.DataFrame(columns, index=pd.Index([], dtype=float, name="mu_true"))
    mu = rows["mu_true"].round(3)
    frame = pd.DataFrame({"mu_true": mu})
    for bank, _ in BANKS:
        frame[bank] = (rows[f"mu_{bank}"] - rows["mu_true"]) ** 2
    groups = frame.groupby("mu_true")
    out = pd.DataFrame({"rows": groups.size()})
    for bank, _ in BANKS:
        out[f"rmse_{bank}"] = np.sqrt(groups[bank].mean())
    return out


def contraction(network: pd.DataFrame, floor: float = 1e-9) -> float:
    """Median ratio of successive consensus disagreements over the beacon rounds (module doc)."""
    d = network["disagreement"].to_numpy(dtype=float)
    if len(d) < 2:
        return math.nan
    prev, cur = d[:-1], d[1:]
    ok = (prev > floor) & np.isfinite(cur)
    return float(np.median(cur[ok] / prev[ok])) if ok.any() else math.nan


CONFIDENCE = 0.95  # of the intervals over seeds


def mean_interval(values: pd.Series) -> tuple[float, float, float]:
    """Mean of the finite values with its Student t interval (module doc); NaN bounds with
    fewer than two values."""
    x = values.to_numpy(dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan, math.nan, math.nan
    centre = float(x.mean())
    if x.size < 2:
        return centre, math.nan, math.nan
    half = stats.t.ppf(0.5 + CONFIDENCE / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return centre, centre - float(half), centre + float(half)


def edge_of(lanes: pd.Series) -> pd.Series:
    """The edge of each lane id (`<edge>_<index>`); junction (internal) lanes give None."""
    edges = lanes.astype(str).str.rsplit("_", n=1).str[0]
    return edges.where(~lanes.astype(str).str.startswith(":"))


def road_directions(vehicles: pd.DataFrame, edges: Sequence[str]) -> list[list[str]]:
    """The map's edges as chains in driving order (module doc), each edge in one chain."""
    rows = vehicles.assign(edge=edge_of(vehicles["lane"])).dropna(subset=["edge"])
    rows = rows.sort_values(["vehicle", "t"], kind="stable")
    nxt = rows.groupby("vehicle")["edge"].shift(-1)
    moves = pd.DataFrame({"edge": rows["edge"], "next": nxt})
    moves = moves[moves["next"].notna() & (moves["edge"] != moves["next"])]
    known = set(edges)
    moves = moves[moves["next"].isin(known)]
    # per edge the most frequent next edge (ties: the first name)
    counts = moves.value_counts().reset_index(name="n")
    best = counts.sort_values(["n", "next"], ascending=[False, True], kind="stable")
    best = best.drop_duplicates("edge")
    successor = dict(zip(best["edge"], best["next"], strict=True))
    has_predecessor = set(successor.values())
    order = sorted(known, key=lambda e: (e in has_predecessor, _natural_key(e)))
    chains, placed = [], set()
    for start in order:
        chain, edge = [], start
        while edge is not None and edge not in placed:
            chain.append(edge)
            placed.add(edge)
            edge = successor.get(edge)
        if chain:
            chains.append(chain)
    return chains


def map_picture(
    cells: pd.DataFrame, chain: Sequence[str], interval_s: float, lengths: dict[str, float]
) -> dict:
    """The time–space picture of one direction (module doc): `t_edges` [s] (the map of a row
    time t_i over (t_{i−1}, t_i], the first over `interval_s` before it), `x_edges` [m] along
    the direction, and the (positions × times) arrays `mu_hat` (union map) and
    `mu_true`, NaN where no cell is known."""
    extent = cells.groupby("edge")["end_m"].max()
    length = [lengths.get(edge, extent[edge]) for edge in chain]
    offset = dict(zip(chain, np.concatenate([[0.0], np.cumsum(length)[:-1]]), strict=True))
    own = cells[cells["edge"].isin(chain)]
    start = own["edge"].map(offset) + own["start_m"]
    end = own["edge"].map(offset) + own["end_m"]
    x_edges = np.unique(np.concatenate([start, end]))
    times = np.unique(cells["t"])
    # the map at a row time is drawn over the interval up to it
    first = max(0.0, times[0] - (times[1] - times[0] if len(times) > 1 else interval_s))
    frame = pd.DataFrame(
        {"row": np.searchsorted(x_edges, start), "col": np.searchsorted(times, own["t"])}
    )
    out = {"t_edges": np.concatenate([[first], times]), "x_edges": x_edges}
    for name, column in (("mu_hat", "mu_union"), ("mu_true", "mu_true")):
        mean = frame.assign(v=own[column].to_numpy()).groupby(["row", "col"])["v"].mean()
        grid = np.full((max(len(x_edges) - 1, 0), len(times)), np.nan)
        grid[mean.index.get_level_values(0), mean.index.get_level_values(1)] = mean.to_numpy()
        out[name] = grid
    return out


def entry_leads(rows: pd.DataFrame) -> pd.DataFrame:
    """Low-friction entries in the recorded rows and their leads (module doc): vehicle, t,
    lead_s. `rows`: the estimating rows sorted by vehicle and time."""
    mu = rows["mu_true"].to_numpy()
    same = rows["vehicle"].eq(rows["vehicle"].shift()).to_numpy()
    prev_mu = np.concatenate([[np.nan], mu[:-1]])
    entered = same & (prev_mu >= HIGH_MU) & (mu <= LOW_MU)
    warns = (rows["mu_ahead"] <= WARN_FACTOR * LOW_MU).to_numpy()
    # since when each row's vehicle has warned without a break (NaN: not warning)
    streak = np.cumsum(~warns | ~same)
    t = rows["t"].to_numpy(dtype=float)
    first = pd.Series(np.where(warns, t, np.nan)).groupby(streak).transform("min").to_numpy()
    since_before = np.concatenate([[np.nan], np.where(warns, first, np.nan)[:-1]])
    lead = np.nan_to_num(t - since_before, nan=0.0)
    return pd.DataFrame(
        {"vehicle": rows["vehicle"][entered], "t": t[entered], "lead_s": lead[entered]}
    ).reset_index(drop=True)


def _read_toml(path: Path) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        return {}


def _read_table(folder: Path, name: str) -> pd.DataFrame | None:
    """A run table from its Parquet (or CSV) file, None when the run has none."""
    for suffix, read in (("parquet", pd.read_parquet), ("csv", pd.read_csv)):
        path = folder / f"{name}.{suffix}"
        if path.is_file():
            return read(path)
    return None


class Run:
    """A run folder's tables and metrics (tables that the run did not write are None)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.summary = json.loads((self.folder / "summary.json").read_text(encoding="utf-8"))
        self.config = _read_toml(self.folder / "config.toml")
        self.interval_s = float(self.config.get("record", {}).get("interval_s", 1.0))
        self.vehicles = _read_table(self.folder, "vehicles")
        self.network = _read_table(self.folder, "network")
        self.ego = _read_table(self.folder, "ego")
        self.map = _read_table(self.folder, "map")
        self.map_interval_s = float(self.config.get("record", {}).get("map_interval_s", 10.0))
        empty = pd.DataFrame(columns=["t", "vehicle", "theta_local", "theta_true"])
        self.rows = estimated_rows(self.vehicles if self.vehicles is not None else empty)

    def edge_lengths(self) -> dict[str, float]:
        """Edge lengths [m] of the run's network when it is a file at hand, else {}."""
        scenario = self.config.get("scenario", {})
        if scenario.get("sumocfg") or scenario.get("ring_length_m"):
            return {}
        net = scenario.get("net_file") or nets.builtin_net(scenario.get("net", "highway"))
        try:
            return nets.edge_lengths(Path(net))
        except (OSError, ElementTree.ParseError):
            return {}

    def metrics(self) -> dict[str, float]:
        """Flat report metrics of this run (module doc)."""
        conv = convergence_times(self.rows) if not self.rows.empty else None
        out: dict[str, float] = {}
        for bank, _ in BANKS:
            times = conv[f"t_{bank}"] if conv is not None else pd.Series(dtype=float)
            out[f"t10_{bank}_s"] = float(times.mean()) if times.notna().any() else math.nan
            out[f"converged_{bank}"] = float(times.notna().mean()) if len(times) else math.nan
        out["stretches"] = float(len(conv)) if conv is not None else 0.0
        net = self.network
        has_net = net is not None and not net.empty
        out["mean_degree"] = float(net["mean_degree"].mean()) if has_net else math.nan
        out["components_mean"] = float(net["components"].mean()) if has_net else math.nan
        out["contraction"] = contraction(net) if has_net else math.nan
        if has_net:
            sent = net["delivered"] + net["dropped"]
            out["delivered_share"] = float(net["delivered"].sum() / max(sent.sum(), 1))
        ego = self.ego
        if ego is not None and not ego.empty:
            out["ego_collided"] = float(ego["collision"].astype(bool).any())
            out["ego_min_ttc_s"] = float(ego["ttc"].min())
            out["ego_rmse_mu_hat"] = float(np.sqrt(((ego["mu_hat"] - ego["mu_true"]) ** 2).mean()))
            out["ego_infeasible"] = float((ego["status"].astype(str) != "optimal").sum())
        return out | self.liar_metrics()

    def liar_metrics(self) -> dict[str, float]:
        """Against lying vehicles (model.md §15): the configured share of liars, and of the
        honest connected vehicles' recorded time on low friction (μ_true ≤ LOW_MU) the share
        with mu_coop within ICE_TOLERANCE of μ_true and the mean |mu_coop − μ_true|."""
        faults = self.config.get("sensors", {}).get("faults", [])
        share = sum(f.get("fraction", 0.0) for f in faults if f.get("kind") == "lying")
        rows = self.rows
        out = {"liar_fraction": float(share), "trim_sources": float(
            self.config.get("map", {}).get("trim_sources", 0))}  # fmt: skip
        if rows.empty or "fault" not in rows or "mu_coop" not in rows:
            return out | {"honest_ice_within20": math.nan, "honest_ice_mae": math.nan}
        ice = rows[rows["fault"].isna() & (rows["mu_true"] <= LOW_MU) & rows["mu_coop"].notna()]
        error = (ice["mu_coop"] - ice["mu_true"]).abs()
        within = (error <= ICE_TOLERANCE * ice["mu_true"]).mean() if len(ice) else math.nan
        return out | {"honest_ice_within20": float(within),
                      "honest_ice_mae": float(error.mean()) if len(ice) else math.nan}  # fmt: skip


# ============================================================================ figures


def _save(fig: plt.Figure, path: Path, rect: tuple[float, ...] | None = (0, 0, 1, 1)) -> str:
    """Save and close (`rect` None: the figure lays itself out)."""
    if rect is not None:
        fig.tight_layout(rect=rect)
    fig.savefig(path, dpi=DPI)
    for hook in FIGURE_HOOKS:
        hook(fig, path)
    plt.close(fig)
    return path.name


def _no_data(ax: plt.Axes, text: str = "no data") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes)


def _agents(rows: pd.DataFrame, count: int) -> list[str]:
    """The vehicles with the longest records; ties: those that saw more surfaces, then by id."""
    if rows.empty:
        return []
    stats = rows.groupby("vehicle").agg(n=("t", "size"), surfaces=("mu_true", "nunique"))
    stats["key"] = [_natural_key(v) for v in stats.index]
    ranked = sorted(stats.itertuples(), key=lambda s: (-s.surfaces, -s.n, s.key))
    return [s.Index for s in ranked[:count]]


def fig_estimates(run: Run, path: Path) -> str:
    """Paper Fig. 4: every shown agent's local and cooperative θ̂ against its truth θ*."""
    rows = run.rows
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    shown = _agents(rows, MAX_AGENTS_SHOWN)
    for ax, (bank, label) in zip(axes, BANKS, strict=True):
        if not shown:
            _no_data(ax)
        for i, v in enumerate(shown):
            r = rows[rows["vehicle"] == v]
            color = f"C{i % 10}"
            ax.plot(r["t"], r[f"theta_{bank}"], color=color, lw=1.0, label=v)
            ax.plot(r["t"], r["theta_true"], color=color, lw=0.8, ls=":")
        ax.set_title(f"{label} estimate per agent (dotted: truth θ*)")
        ax.set_xlabel("time t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("road factor θ̂ = μs/μ̂_max [-]")
    if shown:
        axes[1].legend(fontsize=7, ncol=2, title="vehicle", title_fontsize=7, loc="best")
    return _save(fig, path)


def fig_agent(run: Run, path: Path) -> tuple[str, str | None]:
    """Paper Fig. 5a: one agent's local and cooperative θ̂, the fleet average of the local
    estimates, and the truth. Returns the file name and the agent."""
    rows = run.rows
    fig, ax = plt.subplots(figsize=(8, 4.2))
    agent = (_agents(rows, 1) or [None])[0]
    if agent is None:
        _no_data(ax)
    else:
        r = rows[rows["vehicle"] == agent]
        avg = rows.groupby("t")["theta_local"].mean()
        ax.plot(r["t"], r["theta_local"], "--", color="C0", lw=1.2, label="local (LSPI) θ̂")
        ax.plot(r["t"], r["theta_coop"], "-", color="C3", lw=1.5, label="cooperative θ̂")
        ax.plot(
            avg.index, avg.to_numpy(), "-", color="C2", lw=1.2, label="fleet average of local θ̂"
        )
        ax.plot(r["t"], r["theta_true"], "-", color="C4", lw=1.5, label="truth θ*")
        ax.set_title(f"agent {agent}: local vs cooperative vs fleet average")
        ax.legend(fontsize=8)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("road factor θ [-]")
    ax.grid(alpha=0.3)
    return _save(fig, path), agent


def fig_je(run: Run, agent: str | None, path: Path) -> str:
    """Paper Fig. 5b: Je(t) of the agent and of the fleet, local vs cooperative."""
    rows = run.rows
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.0))
    if agent is None:
        for ax in axes:
            _no_data(ax)
    else:
        je = je_curves(rows[rows["vehicle"] == agent], run.interval_s)
        fleet = fleet_je(rows, run.interval_s)
        for ax, frame, title in (
            (axes[0], je.set_index("t").rename(columns=lambda c: c.removeprefix("je_")), agent),
            (axes[1], fleet, "fleet: ∫ mean_i |θ̂_i − θ*_i| dt"),
        ):
            for (bank, label), style in zip(BANKS, ("--", "-"), strict=True):
                ax.plot(frame.index, frame[bank], style, lw=1.5, label=label)
            ax.set_title(f"Je(t) = ∫|θ̂ − θ*| dt — {title}")
            ax.legend(fontsize=8)
    for ax in axes:
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("accumulated error Je [s]")
        ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_network(run: Run, path: Path) -> str:
    """Network statistics per beacon round (model.md §6, §10)."""
    net = run.network
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5), sharex=True)
    (a, b), (c, d) = axes
    if net is None or net.empty:
        for ax in axes.flat:
            _no_data(ax)
    else:
        t = net["t"]
        a.plot(t, net["vehicles"], label="connected vehicles")
        a.plot(t, net["components"], label="connected components")
        a.set_ylabel("count [-]")
        a.legend(fontsize=8)
        b.plot(t, net["mean_degree"], label="mean degree")
        if "min_degree" in net:
            b.plot(t, net["min_degree"], label="min degree", alpha=0.7)
        b.set_ylabel("neighbours [-]")
        b.legend(fontsize=8)
        sent = (net["delivered"] + net["dropped"]).replace(0, np.nan)
        c.plot(t, net["links_in_range"], label="links in range")
        c.plot(t, net["delivered"], label="delivered")
        c.set_ylabel("directed links [-]")
        ax2 = c.twinx()
        ax2.plot(t, net["delivered"] / sent, color="C3", lw=0.8, label="delivered share")
        ax2.set_ylabel("delivered share [-]", color="C3")
        ax2.set_ylim(0, 1.05)
        c.legend(fontsize=8, loc="lower left")
        positive = net["disagreement"].where(net["disagreement"] > 0)
        d.semilogy(t, positive)
        d.set_ylabel("disagreement max|θ_i − mean θ| [-]")
    for ax in axes[1]:
        ax.set_xlabel("time t [s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    return _save(fig, path)


def fig_ego(run: Run, path: Path) -> str:
    """The ego: trajectory, gap and TTC, μ̂ against μ_true, speed and commands."""
    ego = run.ego
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5))
    (a, b), (c, d) = axes
    a.plot(ego["x"], ego["y"], lw=1.2)
    hit = ego[ego["collision"].astype(bool)]
    if not hit.empty:
        a.plot(hit["x"], hit["y"], "rx", label="collision")
        a.legend(fontsize=8)
    a.set_xlabel("x [m]")
    a.set_ylabel("y [m]")
    a.set_title("ego trajectory")
    b.plot(ego["t"], ego["min_gap"], color="C0")
    b.axhline(0.0, color="k", lw=0.6)
    b.set_xlabel("time t [s]")
    b.set_ylabel("minimum gap [m]", color="C0")
    b2 = b.twinx()
    b2.plot(ego["t"], ego["ttc"].where(ego["ttc"] <= TTC_SHOWN_S), color="C1", lw=1.0)
    b2.set_ylim(0, TTC_SHOWN_S)
    b2.set_ylabel(f"time to collision [s] (≤ {TTC_SHOWN_S:g} s shown)", color="C1")
    b.set_title("gap to the nearest vehicle and time to collision")
    sources = ", ".join(sorted(set(ego["mu_source"].astype(str))))
    c.plot(ego["t"], ego["mu_hat"], label=f"μ̂ used by the MPC ({sources})")
    c.plot(ego["t"], ego["mu_true"], label="μ_true under the ego")
    c.set_xlabel("time t [s]")
    c.set_ylabel("peak friction μ [-]")
    c.legend(fontsize=8)
    d.plot(ego["t"], ego["vx"], color="C0", label="vx [m/s]")
    d.set_xlabel("time t [s]")
    d.set_ylabel("speed vx [m/s]")
    d2 = d.twinx()
    d2.plot(ego["t"], ego["ax_cmd"], color="C1", lw=0.8, label="ax commanded")
    d2.plot(ego["t"], ego["ax"], color="C2", lw=0.8, label="ax applied")
    d2.set_ylabel("longitudinal accel [m/s²]")
    d2.legend(fontsize=8, loc="lower right")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    return _save(fig, path)


MU_COLOURS = "RdYlGn"  # red: ice, green: dry


def fig_map(run: Run, path: Path) -> str:
    """The friction map as time–space pictures: one row per direction of the road, the union
    map's μ̂ and the truth side by side (module doc)."""
    cells = run.map
    directions = road_directions(run.vehicles, sorted(set(cells["edge"]), key=_natural_key))
    fig, axes = plt.subplots(
        len(directions), 2, figsize=(11, 1.2 + 3.0 * len(directions)), squeeze=False,
        sharex=True, layout="constrained",
    )  # fmt: skip
    top = max(1.0, float(np.nanmax(cells[["mu_union", "mu_true"]].to_numpy())))
    for row, chain in zip(axes, directions, strict=True):
        picture = map_picture(cells, chain, run.map_interval_s, run.edge_lengths())
        for ax, name, title in zip(row, ("mu_hat", "mu_true"), ("map μ̂ (union)", "μ_true"),
                                   strict=True):  # fmt: skip
            mesh = ax.pcolormesh(
                picture["t_edges"], picture["x_edges"], picture[name],
                cmap=MU_COLOURS, vmin=0.0, vmax=top, shading="flat",
            )  # fmt: skip
            ax.set_title(f"{title}: {chain[0]} → {chain[-1]}", fontsize=9)
            ax.set_ylabel("along the road [m]")
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.colorbar(mesh, ax=axes, label="peak friction μ [-] (mean over the lanes)", shrink=0.9)
    fig.suptitle("the fleet's friction map against the road (white: no cell known)")
    return _save(fig, path, rect=None)


def fig_warnings(run: Run, leads: pd.DataFrame, warn_lead_s: float, path: Path) -> str:
    """Warn-ahead from the recorded rows: the lead of every low-friction entry, and how many
    connected vehicles on the dry road are warned of low friction ahead at each time."""
    rows = run.rows
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    if leads.empty:
        _no_data(a, "no low-friction entry")
    else:
        a.hist(leads["lead_s"], bins=20, color="C0")
        a.axvline(warn_lead_s, color="C3", ls="--", label=f"warned: lead ≥ {warn_lead_s:g} s")
        a.legend(fontsize=8)
    a.set_xlabel("lead: warned this long before the entry [s]")
    a.set_ylabel("low-friction entries [-]")
    a.set_title(f"{len(leads)} low-friction entries (recorded rows)")
    warned = (rows["mu_ahead"] <= WARN_FACTOR * LOW_MU) & (rows["mu_true"] >= HIGH_MU)
    counts = pd.DataFrame({"t": rows["t"], "warned": warned, "low": rows["mu_true"] <= LOW_MU})
    counts = counts.groupby("t")[["warned", "low"]].sum()
    b.plot(counts.index, counts["warned"], label=f"on μ ≥ {HIGH_MU:g}, warned of μ̂ ≤ "
           f"{WARN_FACTOR * LOW_MU:.2g} ahead")  # fmt: skip
    b.plot(counts.index, counts["low"], label=f"on μ ≤ {LOW_MU:g}")
    b.set_xlabel("time t [s]")
    b.set_ylabel("connected vehicles [-]")
    b.set_title("warned vehicles over time")
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    return _save(fig, path)


# ============================================================================ markdown


def _fmt(value, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, float | np.floating):
        if math.isnan(value):
            return "–"
        return f"{value:.{digits}g}"
    return str(value)


def _md_table(header: Sequence[str], rows: Sequence[Sequence]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) for v in row) + " |" for row in rows]
    return lines


def _run_numbers(run: Run) -> list[str]:
    """Markdown: the key numbers of a run (summary keys and report metrics)."""
    s, m = run.summary, run.metrics()
    lines = [
        "## Key numbers",
        "",
        *_md_table(
            ["metric", "local (LSPI)", "cooperative"],
            [
                ["mean Je [s] (θ, summary)", s.get("je_local_mean"), s.get("je_coop_mean")],
                ["mean Je [s] (μ, summary)", s.get("je_mu_local_mean"), s.get("je_mu_coop_mean")],
                ["RMSE of μ̂ [-] (summary)", s.get("rmse_mu_local"), s.get("rmse_mu_coop")],
                ["mean time to within 10 % [s]", m["t10_local_s"], m["t10_coop_s"]],
                ["share of stretches converged [-]", m["converged_local"], m["converged_coop"]],
            ],
        ),
        "",
        f"Stretches of constant μ_true that start more than 10 % off: {int(m['stretches'])}.",
        "",
    ]
    surfaces = error_by_surface(run.rows)
    if len(surfaces):
        lines += ["Error by road surface (recorded rows):", ""]
        lines += _md_table(
            ["μ_true", "rows", "RMSE μ̂ local", "RMSE μ̂ cooperative"],
            [[mu, int(r.rows), r.rmse_local, r.rmse_coop] for mu, r in surfaces.iterrows()],
        )
        lines.append("")
    lines += [
        f"Network: mean degree {_fmt(m['mean_degree'], 3)}, mean components "
        f"{_fmt(m['components_mean'], 3)}, delivered share {_fmt(m.get('delivered_share'), 3)}, "
        f"consensus contraction per round (median) {_fmt(m['contraction'], 3)}.",
        "",
    ]
    if run.ego is not None and not run.ego.empty:
        status = run.ego["status"].astype(str).value_counts()
        lines += [
            f"Ego: collisions {_fmt(s.get('collisions'))}, minimum gap "
            f"{_fmt(s.get('min_gap_m'), 3)} m, friction-circle violations "
            f"{_fmt(s.get('friction_violations'))}, MPC solve p50/p95 "
            f"{_fmt(s.get('mpc_solve_ms_p50'), 3)}/{_fmt(s.get('mpc_solve_ms_p95'), 3)} ms, "
            f"MPC status {', '.join(f'{k} {v}' for k, v in status.items())}.",
            "",
        ]
    return lines


def _map_lines(run: Run, leads: pd.DataFrame, warn_lead_s: float) -> list[str]:
    """Markdown: the map's and the warnings' numbers, the loop's (summary) beside those
    recomputed from the recorded tables (module doc)."""
    s, rows, cells = run.summary, run.rows, run.map
    last = cells[cells["t"] == cells["t"].max()]
    low = rows[rows["mu_true"] <= LOW_MU]
    over = (low["mu_coop"] > 1.1 * low["mu_true"]).mean() if len(low) else math.nan
    warned = (leads["lead_s"] >= warn_lead_s).mean() if len(leads) else math.nan
    lead = leads["lead_s"].median() if len(leads) else math.nan
    rmse = float(np.sqrt(((last["mu_union"] - last["mu_true"]) ** 2).mean()))
    table = [
        ["low-friction entries", s.get("low_mu_entries"), len(leads)],
        [f"warned share (lead ≥ {warn_lead_s:g} s)", s.get("warned_share"), warned],
        ["median lead [s]", s.get("warn_lead_s_median"), lead],
        ["overestimate share on μ ≤ 0.3 (μ̂_coop > 1.1·μ)", s.get("overestimate_share_low_mu"),
         over],
        ["cells known at the end", s.get("map_cells_known"), len(last)],
        ["map RMSE of μ̂ at the end [-]", s.get("map_rmse_mu"), rmse],
        ["beacon size p95 [bytes]", s.get("beacon_bytes_p95"), None],
    ]  # fmt: skip
    return [
        "## The friction map and warnings",
        "",
        *_md_table(["metric", "loop (every SUMO step)", "recorded rows"], table),
        "",
        f"Recorded rows every {run.interval_s:g} s (vehicles) and every map row time "
        "(map.parquet): leads and entries from them are sampled that coarsely (definitions in "
        "`coopest/report.py`).",
        "",
    ]


def run_report(folder: Path) -> Path:
    """Figures and report.md of one run folder; returns the report's path."""
    run = Run(folder)
    s = run.summary
    estimates_png = fig_estimates(run, folder / "estimates.png")
    agent_png, agent = fig_agent(run, folder / "agent.png")
    figures = [
        ("Estimates per agent against the truth (paper Fig. 4)", estimates_png),
        (f"Local vs cooperative vs fleet average, agent {agent} (paper Fig. 5a)", agent_png),
        ("Accumulated error Je (paper Fig. 5b)", fig_je(run, agent, folder / "je.png")),
        ("Network statistics per beacon round", fig_network(run, folder / "network.png")),
    ]  # fmt: skip
    if run.ego is not None and not run.ego.empty:
        figures.append(("Ego vehicle", fig_ego(run, folder / "ego.png")))
    map_lines = []
    if run.map is not None and not run.map.empty:
        warn_lead_s = float(run.config.get("metrics", {}).get("warn_lead_s", 3.0))
        leads = entry_leads(run.rows)
        map_lines = _map_lines(run, leads, warn_lead_s)
        figures.append(("The friction map in time and space", fig_map(run, folder / "map.png")))
        png = fig_warnings(run, leads, warn_lead_s, folder / "warnings.png")
        figures.append(("Warnings of low friction ahead", png))
    lines = [
        f"# Run report: {s.get('experiment', folder.name)}",
        "",
        f"Folder `{folder}`; seed {s.get('seed')}; {_fmt(s.get('duration_s'))} s simulated "
        f"in {_fmt(s.get('wall_s'), 3)} s wall (real-time factor "
        f"{_fmt(s.get('real_time_factor'), 3)}); {s.get('vehicles_total')} vehicles, "
        f"{s.get('connected_total', '–')} connected. Tables recorded every {run.interval_s:g} s.",
        "",
        *_run_numbers(run),
        *map_lines,
        "## Figures",
        "",
    ]
    for title, name in figures:
        lines += [f"### {title}", "", f"![{title}]({name})", ""]
    path = folder / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# ============================================================================ sweeps


def _axes(folder: Path, table: pd.DataFrame) -> list[list[str]]:
    """The sweep's axes (lists of keys set together), from sweep.toml or the table."""
    sweep = _read_toml(folder / "sweep.toml").get("sweep", {})
    settings = {"seeds", "paired", "timeout_s"}
    axes = [[k.strip() for k in key.split(",")] for key in sweep if key not in settings]
    axes = [keys for keys in axes if all(k in table.columns for k in keys)]
    if axes:
        return axes
    cols = list(table.columns)
    return [[c] for c in cols[cols.index("point") + 1 : cols.index("replicate")]]


def _unit(key: str) -> str:
    """The unit of a dotted experiment key ("" when it has none or is unknown)."""
    cls: type = config.Experiment
    *sections, name = key.split(".")
    for section in sections:
        hints = typing.get_type_hints(cls)
        if section not in hints or not dataclasses.is_dataclass(hints[section]):
            return ""
        cls = hints[section]
    fields = {f.name: f for f in dataclasses.fields(cls)}
    return fields[name].metadata.get("unit", "") if name in fields else ""


def _label(keys: list[str], units: bool = True) -> str:
    """An axis label: the last part of each key, with its unit (no brackets: `units=False`)."""
    parts = [k.split(".")[-1] + (f" [{_unit(k)}]" if units and _unit(k) else "") for k in keys]
    return " / ".join(parts)


def _axis_values(frame: pd.DataFrame, keys: list[str]) -> pd.Series:
    if len(keys) == 1:
        return frame[keys[0]]
    return frame[keys].astype(str).agg("/".join, axis=1)


def sweep_metrics(folder: Path, table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The sweep table's ok rows joined with each run's report metrics, and the error by
    surface of every ok run (long format: run, mu_true, rows, rmse_local, rmse_coop)."""
    ok = table[table["status"] == "ok"].reset_index(drop=True)
    metrics, surfaces = [], []
    for run_id, run_dir in zip(ok["run"], ok["run_dir"], strict=True):
        run = Run(folder / run_dir)
        metrics.append(run.metrics())
        surfaces.append(error_by_surface(run.rows).reset_index().assign(run=run_id))
    data = pd.concat([ok, pd.DataFrame(metrics)], axis=1)
    columns = ["run", "mu_true", "rows", "rmse_local", "rmse_coop"]
    by_surface = pd.concat(surfaces, ignore_index=True) if surfaces else pd.DataFrame()
    return data, by_surface.reindex(columns=columns)


SWEEP_PANELS = (
    ("RMSE of μ̂ [-]", [("rmse_mu_local", "--"), ("rmse_mu_coop", "-")]),
    ("mean Je [s]", [("je_local_mean", "--"), ("je_coop_mean", "-")]),
    ("time to within 10 % [s]", [("t10_local_s", "--"), ("t10_coop_s", "-")]),
    ("consensus contraction per round [-]", [("contraction", "-")]),
)  # (y label, [(column, line style)]): local dashed, cooperative solid
WARN_PANELS = (
    ("warned share of low-friction entries [-]", [("warned_share", "-")]),
    ("median lead before the entry [s]", [("warn_lead_s_median", "-")]),
    ("overestimate share on μ ≤ 0.3 [-]", [("overestimate_share_low_mu", "-")]),
    ("RMSE of μ̂ on μ ≤ 0.3 [-]", [("rmse_ice_local", "--"), ("rmse_ice_coop", "-")]),
)


def _spread(values: pd.Series, bars: str) -> tuple[float, float, float]:
    """Mean and the bar's ends: min–max (`bars` = "range") or the 95 % interval ("ci")."""
    if bars == "ci":
        return mean_interval(values)
    return float(values.mean()), float(values.min()), float(values.max())


def fig_versus(
    data: pd.DataFrame,
    axis: list[str],
    others: list[list[str]],
    path: Path,
    panels: Sequence = SWEEP_PANELS,
    bars: str = "range",
) -> str:
    """Metrics against one swept axis, one colour per combination of the other axes; markers:
    mean over seeds, bars: min–max or the 95 % interval (`bars`), dots: seeds; solid/filled:
    cooperative, dashed/open: local."""
    x_all = _axis_values(data, axis)
    numeric = pd.api.types.is_numeric_dtype(x_all)
    categories = list(dict.fromkeys(x_all))
    position = (lambda v: v) if numeric else (lambda v: categories.index(v))
    group_keys = [k for keys in others for k in keys]
    groups = list(data.groupby(group_keys, sort=False)) if group_keys else [((), data)]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for ax, (ylabel, columns) in zip(axes.flat, panels, strict=True):
        for gi, (_, g) in enumerate(groups):
            x = _axis_values(g, axis).map(position)
            color = f"C{gi % 10}"
            for col, style in columns:
                if col not in g or g[col].isna().all():
                    continue
                spread = g.groupby(x)[col].apply(lambda v: _spread(v, bars)).sort_index()
                mean, low, high = (np.array([v[i] for v in spread]) for i in range(3))
                ax.errorbar(
                    spread.index, mean, yerr=[mean - low, high - mean],
                    fmt="o" + style, color=color, capsize=3, lw=1.3,
                    mfc="white" if style == "--" else color,
                )  # fmt: skip
                ax.plot(x, g[col], ".", color=color, alpha=0.35, ms=4)
        ax.set_ylabel(ylabel)
        ax.set_xlabel(_label(axis))
        if not numeric:
            ax.set_xticks(range(len(categories)), [str(c) for c in categories], rotation=15)
        ax.grid(alpha=0.3)
    handles = [
        plt.Line2D([], [], color="k", ls="-", marker="o", label="cooperative"),
        plt.Line2D([], [], color="k", ls="--", marker="o", mfc="white", label="local (LSPI)"),
    ]
    for gi, (gname, _) in enumerate(groups if group_keys else []):
        gname = gname if isinstance(gname, tuple) else (gname,)
        tag = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in zip(group_keys, gname, strict=True))
        handles.append(plt.Line2D([], [], color=f"C{gi % 10}", lw=6, label=tag))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=8)
    shown = "bars 95 % interval" if bars == "ci" else "bars min–max"
    fig.suptitle(f"versus {_label(axis)} (mean over seeds, {shown}, dots single seeds)")
    rows = math.ceil(len(handles) / 4)
    return _save(fig, path, rect=(0, 0.035 * rows + 0.01, 1, 1))


def fig_degree(data: pd.DataFrame, axis: list[str], path: Path) -> str:
    """Estimation error of every run against its mean degree, coloured by the first axis;
    filled: cooperative, open: local."""
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    values = _axis_values(data, axis) if axis else pd.Series("all runs", index=data.index)
    for i, v in enumerate(dict.fromkeys(values)):
        g = data[values == v]
        color = f"C{i % 10}"
        tag = f"{_label(axis)} = {v}" if axis else v
        ax.plot(g["mean_degree"], g["rmse_mu_coop"], "o", color=color, label=tag)
        ax.plot(g["mean_degree"], g["rmse_mu_local"], "o", mfc="white", color=color)
    ax.plot([], [], "ko", label="cooperative")
    ax.plot([], [], "ko", mfc="white", label="local (LSPI)")
    ax.set_xlabel("mean degree over the run [neighbours]")
    ax.set_ylabel("RMSE of μ̂ [-]")
    ax.set_title("estimation error versus mean degree (one marker per run)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def _liar_groups(data: pd.DataFrame, column: str) -> pd.DataFrame:
    """Per (trim_sources, liar_fraction): runs, mean of `column` and its 95 % interval
    (Student t over the seeds)."""

    def summary(values: pd.Series) -> pd.Series:
        mean, _, high = mean_interval(values)
        return pd.Series({"runs": int(values.notna().sum()), "mean": mean, "half": high - mean})

    keys = ["trim_sources", "liar_fraction"]
    return data.groupby(keys)[column].apply(summary).unstack().reset_index()


LIAR_PANELS = (  # column, y label, y limits (None: scaled to the data)
    ("honest_ice_mae", "honest vehicles on ice: mean |μ̂ − μ| [-]", (0, None)),
    ("honest_ice_within20", "honest time on ice with μ̂ within 20 % [-]", None),
    ("warned_share", "warned share of low-friction entries [-]", (0, 1.05)),
)


def fig_liars(data: pd.DataFrame, path: Path) -> str:
    """Against the share of liars claiming dry, one line per F (map.trim_sources): the honest
    vehicles' mean |μ̂ − μ| on low friction, their share of that time with μ̂ within 20 % of
    the truth, and the warned share (LIAR_PANELS); markers: mean over seeds, bars: 95 %
    interval. The first two are scaled to their data (their differences are a few per cent)."""
    fig, axes = plt.subplots(1, len(LIAR_PANELS), figsize=(14, 4.2))
    for ax, (column, label, limits) in zip(axes, LIAR_PANELS, strict=True):
        groups = _liar_groups(data, column)
        for i, (f, g) in enumerate(groups.groupby("trim_sources")):
            ax.errorbar(100 * g["liar_fraction"], g["mean"], yerr=g["half"], marker="o",
                        capsize=3, color=f"C{i}", label=f"F = {int(f)}")  # fmt: skip
        ax.set_xlabel("connected vehicles lying (claiming dry) [%]")
        ax.set_ylabel(label)
        if limits is not None:
            ax.set_ylim(*limits)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("liars claiming dry on the ice: mean over seeds, 95 % intervals")
    return _save(fig, path, rect=(0, 0, 1, 0.94))


def _liars_lines(data: pd.DataFrame) -> list[str]:
    """The liars table: per F and share of liars, the honest on-ice figures and the warned
    share with their 95 % intervals."""
    columns = ("honest_ice_within20", "honest_ice_mae", "warned_share")
    groups = [_liar_groups(data, c) for c in columns]
    rows = []
    for i in range(len(groups[0])):
        first = groups[0].iloc[i]
        cells = [f"{g.iloc[i]['mean']:.3f} ± {g.iloc[i]['half']:.3f}" for g in groups]
        share = f"{100 * first['liar_fraction']:.0f} %"
        rows.append([int(first["trim_sources"]), share, int(first["runs"]), *cells])
    header = ["F", "liars", "runs", "honest on ice within 20 %", "honest on ice mean |error|",
              "warned share"]  # fmt: skip
    return ["## Liars claiming dry", "", *_md_table(header, rows), ""]


def fig_surfaces(table: pd.DataFrame, path: Path) -> str:
    """RMSE of μ̂ per road surface (one panel each, for surfaces with at least
    MIN_SURFACE_SHARE of the rows) and grid point: which scheme is right where. `table` is
    indexed by (grid point label, mu_true) with rows, rmse_local, rmse_coop columns."""
    rows = table["rows"].groupby(level="mu_true").sum()
    surfaces = sorted(rows.index[rows >= MIN_SURFACE_SHARE * rows.sum()])
    points = list(dict.fromkeys(table.index.get_level_values("point")))
    fig, axs = plt.subplots(
        1, len(surfaces), figsize=(4.2 * len(surfaces) + 1, 4.8), squeeze=False, sharey=False
    )
    width, pos = 0.4, np.arange(len(points))
    for ax, mu in zip(axs[0], surfaces, strict=True):
        sub = table.xs(mu, level="mu_true").reindex(points)
        ax.bar(pos - width / 2, sub["rmse_local"], width, label="local", color="C0", alpha=0.6)
        ax.bar(pos + width / 2, sub["rmse_coop"], width, label="cooperative", color="C3")
        ax.set_xticks(pos, points, rotation=30, ha="right", fontsize=7)
        ax.set_title(f"on μ_true = {mu:g}")
        ax.set_ylabel("RMSE of μ̂ [-]")
        ax.grid(alpha=0.3, axis="y")
    axs[0][0].legend(fontsize=8)
    return _save(fig, path)


def _point_labels(data: pd.DataFrame, axes: list[list[str]]) -> pd.Series:
    """A readable label of each run's grid point ("all" without axes)."""
    if not axes:
        return pd.Series("all", index=data.index)
    return pd.concat([_axis_values(data, a).astype(str) for a in axes], axis=1).agg(
        ", ".join, axis=1
    )


SWEEP_TABLE_METRICS = (
    "rmse_mu_local", "rmse_mu_coop", "je_local_mean", "je_coop_mean",
    "t10_local_s", "t10_coop_s", "mean_degree", "contraction",
)  # fmt: skip


def _grid_point_lines(data: pd.DataFrame, keys: list[str]) -> list[str]:
    """Markdown: mean ± standard deviation over seeds of the main metrics per grid point."""
    present = [c for c in SWEEP_TABLE_METRICS if c in data]
    grouped = data.groupby(keys, sort=False) if keys else [((), data)]
    rows = []
    for gname, g in grouped:
        cells = [*(gname if isinstance(gname, tuple) else (gname,)), len(g)]
        for c in present:
            mean, std = g[c].mean(), g[c].std(ddof=0)
            cells.append(f"{_fmt(mean, 3)} ± {_fmt(std, 2)}" if len(g) > 1 else _fmt(mean, 3))
        rows.append(cells)
    return [
        "## Mean ± standard deviation over seeds",
        "",
        *_md_table([*[k.split(".")[-1] for k in keys], "runs", *present], rows),
        "",
        "rmse/je from each run's summary (integrated every SUMO step); t10 (time to within "
        "10 %), mean degree and contraction per round from the recorded tables (definitions in "
        "`coopest/report.py`). One row per run with every metric: `report_runs.csv`.",
        "",
    ]


def _surface_section(
    folder: Path, data: pd.DataFrame, by_surface: pd.DataFrame, axes: list[list[str]]
) -> tuple[list[str], str]:
    """Markdown table and figure of the error per road surface and grid point."""
    labels = dict(zip(data["run"], _point_labels(data, axes), strict=True))
    surf = by_surface.assign(point=by_surface["run"].map(labels))
    surf = surf.groupby(["point", "mu_true"], sort=False).agg(
        rows=("rows", "sum"), rmse_local=("rmse_local", "mean"), rmse_coop=("rmse_coop", "mean")
    )
    png = fig_surfaces(surf, folder / "error_by_surface.png")
    lines = [
        "## Error by road surface (mean over seeds)",
        "",
        *_md_table(
            ["grid point", "μ_true", "rows", "RMSE μ̂ local", "RMSE μ̂ cooperative"],
            [[p, mu, int(r.rows), r.rmse_local, r.rmse_coop] for (p, mu), r in surf.iterrows()],
        ),
        "",
    ]
    return lines, png


WARN_TABLE = (
    ("warned_share", "warned share"),
    ("warn_lead_s_median", "median lead [s]"),
    ("overestimate_share_low_mu", "overestimate share on μ ≤ 0.3"),
    ("map_rmse_mu", "map RMSE of μ̂"),
    ("rmse_ice_local", "RMSE μ̂ on μ ≤ 0.3, local"),
    ("rmse_ice_coop", "RMSE μ̂ on μ ≤ 0.3, cooperative"),
)  # (column, heading) of the warn-ahead table


def low_mu_error(by_surface: pd.DataFrame) -> pd.DataFrame:
    """Per run: RMSE of μ̂ over its rows on μ_true ≤ 0.3 (rmse_ice_local, rmse_ice_coop)."""
    low = by_surface[by_surface["mu_true"] <= LOW_MU]
    out = {}
    for bank in ("local", "coop"):
        squares = (low["rows"] * low[f"rmse_{bank}"] ** 2).groupby(low["run"]).sum()
        out[f"rmse_ice_{bank}"] = np.sqrt(squares / low.groupby("run")["rows"].sum())
    return pd.DataFrame(out)


def _interval_text(values: pd.Series) -> str:
    mean, low, high = mean_interval(values)
    if math.isnan(low):
        return _fmt(mean, 3)
    return f"{_fmt(mean, 3)} [{_fmt(low, 3)}, {_fmt(high, 3)}]"


def _warn_lines(data: pd.DataFrame, keys: list[str]) -> list[str]:
    """Markdown: warn-ahead and the error on low friction per grid point, mean [95 %
    interval] over seeds."""
    present = [(c, h) for c, h in WARN_TABLE if c in data and data[c].notna().any()]
    grouped = data.groupby(keys, sort=False) if keys else [((), data)]
    rows = []
    for gname, g in grouped:
        cells = [*(gname if isinstance(gname, tuple) else (gname,)), len(g)]
        rows.append(cells + [_interval_text(g[c]) for c, _ in present])
    return [
        "## Warn-ahead and the error on low friction: mean [95 % interval] over seeds",
        "",
        *_md_table([*[k.split(".")[-1] for k in keys], "runs", *(h for _, h in present)], rows),
        "",
        "Warned share, lead, overestimate share and map RMSE from each run's summary (the "
        "loop's, every SUMO step, model.md §12); the RMSE on μ ≤ 0.3 from the recorded rows; "
        "intervals: Student t over the seeds.",
        "",
    ]


SAFETY_PANELS = (
    ("collisions_per_mvkm", "lane collisions per 10⁶ vehicle-km"),
    ("conflicts_ttc_per_mvkm", "TTC < 1.5 s conflicts per 10⁶ vehicle-km"),
    ("conflicts_drac_per_mvkm", "DRAC > 3.4 m/s² conflicts per 10⁶ vehicle-km"),
    ("warned_share", "warned share of low-friction entries [-]"),
    ("warn_lead_s_median", "median warning lead [s]"),
    ("mean_speed_kmh", "mean speed, vehicle-km / vehicle-hours [km/h]"),
)
SAFETY_TABLE = (*(c for c, _ in SAFETY_PANELS), "travel_time_mean_s")
PENETRATION = "fleet.penetration"


def safety_rates(data: pd.DataFrame) -> pd.DataFrame:
    """Per run: lane collisions and conflicts per million vehicle-km (model.md §13)."""
    per_mvkm = 1e6 / data["vehicle_km"].where(data["vehicle_km"] > 0)
    hours = data["vehicle_hours"].where(data["vehicle_hours"] > 0)
    return data.assign(
        mean_speed_kmh=data["vehicle_km"] / hours,
        collisions_per_mvkm=data["collisions_lane"] * per_mvkm,
        conflicts_ttc_per_mvkm=data["conflicts_ttc"] * per_mvkm,
        conflicts_drac_per_mvkm=data["conflicts_drac"] * per_mvkm,
    )


def safety_table(data: pd.DataFrame, groups: list[str]) -> pd.DataFrame:
    """Mean and 95 % interval of every safety panel per (groups, penetration)."""
    rows = []
    for name, g in data.groupby([*groups, PENETRATION], sort=True):
        name = name if isinstance(name, tuple) else (name,)
        row = dict(zip([*groups, PENETRATION], name, strict=True)) | {"runs": len(g)}
        for column in SAFETY_TABLE:
            row[column], row[f"{column}_low"], row[f"{column}_high"] = mean_interval(g[column])
        rows.append(row)
    return pd.DataFrame(rows)


def fig_safety(table: pd.DataFrame, groups: list[str], path: Path) -> str:
    """The safety panels against penetration, one line per combination of the other axes:
    mean over seeds, shaded 95 % interval (clipped at 0: counts and shares are not negative)."""
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    lines = list(table.groupby(groups, sort=False)) if groups else [((), table)]
    for ax, (column, ylabel) in zip(axes.flat, SAFETY_PANELS, strict=True):
        for i, (name, g) in enumerate(lines):
            name = name if isinstance(name, tuple) else (name,)
            tag = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in zip(groups, name, strict=True))
            x = 100 * g[PENETRATION]
            ax.plot(x, g[column], "o-", color=f"C{i % 10}", label=tag or "all runs", lw=1.4)
            low = g[f"{column}_low"].clip(lower=0)
            ax.fill_between(x, low, g[f"{column}_high"], color=f"C{i % 10}", alpha=0.15)
        ax.set_xlabel("penetration of connected vehicles [%]")
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("friction-aware traffic versus penetration (mean over seeds, 95 % interval)")
    return _save(fig, path)


def _safety_section(folder: Path, data: pd.DataFrame, keys: list[str]) -> tuple[list[str], str]:
    """Markdown table and figure of safety, warnings and travel time against penetration."""
    groups = [k for k in keys if k != PENETRATION]
    table = safety_table(safety_rates(data), groups)
    png = fig_safety(table, groups, folder / "safety_vs_penetration.png")
    shown = list(SAFETY_TABLE)
    rows = [
        [*(r[k] for k in [*groups, PENETRATION]), r["runs"]]
        + [f"{_fmt(r[c], 3)} [{_fmt(r[f'{c}_low'], 3)}, {_fmt(r[f'{c}_high'], 3)}]" for c in shown]
        for _, r in table.iterrows()
    ]
    header = [*(k.split(".")[-1] for k in [*groups, PENETRATION]), "runs", *shown]
    lines = [
        "## Safety versus penetration (mean [95 % interval] over seeds)",
        "",
        *_md_table(header, rows),
        "",
        "Collisions are SUMO's lane collisions (rear-end, lane change, opposite lane): the "
        "collisions of SUMO's junction model (`collisions_junction`) are left out. Conflicts are "
        "encounters logged by SUMO's ssm device (`record.ssm`), counted once per pair of vehicles.",
        "",
    ]
    return lines, png


def sweep_report(folder: Path) -> Path:
    """Figures and report.md of a sweep folder; returns the report's path."""
    table = pd.read_parquet(folder / "sweep.parquet")
    axes = _axes(folder, table)
    keys = [k for a in axes for k in a]
    data, by_surface = sweep_metrics(folder, table)
    failed = table[table["status"] != "ok"]
    name = str(table["experiment"].iloc[0]) if len(table) else folder.name
    lines = [
        f"# Sweep report: {name}",
        "",
        f"Folder `{folder}`: {len(table)} runs, {len(table) - len(failed)} ok, "
        f"{len(failed)} failed; swept: {', '.join(_label(a, False) for a in axes) or 'nothing'} "
        f"over {table['replicate'].nunique() if len(table) else 0} seeds.",
        "",
    ]
    if len(failed):
        lines += ["Failed runs (rerun them with `coopest sweep --resume`):", ""]
        lines += [f"- `{r.run}`: {r.error}" for r in failed.itertuples()]
        lines.append("")
    figures = []
    if not data.empty:
        low_mu = low_mu_error(by_surface)
        data = data.join(low_mu, on="run") if len(low_mu) else data
        data.to_csv(folder / "report_runs.csv", index=False)
        lines += _grid_point_lines(data, keys)
        warn = "warned_share" in data and data["warned_share"].notna().any()
        if warn or len(low_mu):
            lines += _warn_lines(data, keys)
        if "mpc.mu_source" in keys:
            lines += _mu_source_table(data)
        for i, axis in enumerate(axes):
            slug = "_".join(k.split(".")[-1] for k in axis)
            png = fig_versus(data, axis, axes[:i] + axes[i + 1 :], folder / f"versus_{slug}.png")
            title = f"Error, Je, convergence time and contraction versus {_label(axis, False)}"
            figures.append((title, png))
            if warn or len(low_mu):
                png = fig_versus(
                    data, axis, axes[:i] + axes[i + 1 :], folder / f"warn_versus_{slug}.png",
                    WARN_PANELS, bars="ci",
                )  # fmt: skip
                title = f"Warn-ahead and the error on low friction versus {_label(axis, False)}"
                figures.append((title, png))
        if data["mean_degree"].notna().any():
            png = fig_degree(data, axes[0] if axes else [], folder / "error_vs_degree.png")
            figures.append(("Estimation error versus mean degree", png))
        if (data["liar_fraction"] > 0).any():
            png = fig_liars(data, folder / "liars.png")
            figures.append(("Honest vehicles against lying ones", png))
            lines += _liars_lines(data)
        if PENETRATION in keys and "vehicle_km" in data:
            safety_lines, png = _safety_section(folder, data, keys)
            lines += safety_lines
            figures.append(("Safety, warnings and travel time versus penetration", png))
        if by_surface["mu_true"].nunique() > 1:
            surface_lines, png = _surface_section(folder, data, by_surface, axes)
            lines += surface_lines
            figures.append(("Error by road surface and grid point", png))
    lines += ["## Figures", ""]
    for title, png in figures:
        lines += [f"### {title}", "", f"![{title}]({png})", ""]
    path = folder / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _mu_source_table(data: pd.DataFrame) -> list[str]:
    """The ego's safety and the MPC per μ̂ source (over every run of the source)."""
    rows = []
    for source, g in data.groupby("mpc.mu_source", sort=False):
        ego = g.reindex(
            columns=["ego_collided", "ego_min_ttc_s", "ego_rmse_mu_hat", "ego_infeasible"]
        )
        rows.append(
            [
                source,
                len(g),
                int(ego["ego_collided"].sum()),
                g["min_gap_m"].min(),
                g["min_gap_m"].mean(),
                ego["ego_min_ttc_s"].min(),
                int(g["friction_violations"].sum()),
                ego["ego_rmse_mu_hat"].mean(),
                int(ego["ego_infeasible"].sum()),
                g["mpc_solve_ms_p50"].mean(),
                g["mpc_solve_ms_p95"].mean(),
                int(g["collisions"].sum()),
            ]
        )
    header = [
        "μ source", "runs", "runs where the ego collided", "ego min gap [m] (min)",
        "ego min gap [m] (mean)", "ego min TTC [s]", "friction-circle violations",
        "RMSE of the ego's μ̂ [-]", "MPC steps not optimal", "solve p50 [ms]", "solve p95 [ms]",
        "all collisions (any vehicle)",
    ]  # fmt: skip
    return ["## μ-source comparison", "", *_md_table(header, rows), ""]


def write_report(folder: Path) -> Path:
    """`coopest report`: a sweep folder (sweep.parquet) or a run folder (summary.json)."""
    folder = Path(folder)
    if (folder / "sweep.parquet").is_file():
        return sweep_report(folder)
    if (folder / "summary.json").is_file():
        return run_report(folder)
    raise BadInput(f"{folder}: not a run folder (summary.json) nor a sweep folder (sweep.parquet)")
