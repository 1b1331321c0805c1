"""Liars claiming dry on the ice against the friction map (model.md §15), on a scripted
platoon over three seeds: with F = map.trim_sources = 2 and two liars the honest vehicles' μ̂
on the ice stays within 20 % of the truth for ≥ 95 % of their time there and the warned share
stays within 0.1 of the liar-free run with the same F; without trimming the same liars paint
the map's icy cells dry, while the honest vehicles, trusting their own data where they
disagree with the map (model.md §12), are pushed off less often than without trimming."""

import numpy as np
import pandas as pd

from coopest.loop import CoSimulation
from coopest.recording import RunFolder
from coopest.scripted import ScriptedTraffic
from tests.scripted_runs import STEP_S, experiment

N = 16  # vehicles, 30 m apart, at 20 m/s: dry 0–300 m, ice (μ = 0.1) 300–900 m, then dry
LIARS = ("v1", "v3")  # two of the first on the ice: at most two liars in any cell
SEEDS = (1, 2, 3)


def platoon(seed: int) -> ScriptedTraffic:
    """Every vehicle brakes and accelerates at 0.6 m/s² (within the ice's friction), 3 s
    period, phases drawn from the seed."""
    phase = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, N)
    return ScriptedTraffic(
        STEP_S,
        lambda t: 0.6 * np.sin(2 * np.pi * t / 3.0 + phase),
        x0=-30.0 * np.arange(N),
        v0=np.full(N, 20.0),
        mu=(0.9, 0.1, 0.9),
        boundaries_m=(300.0, 900.0),
    )


def honest_on_ice(tmp_path, seed: int, trim: int, liars: tuple[str, ...]) -> tuple[float, ...]:
    """(share of the honest vehicles' time on the ice with |mu_coop − μ| ≤ 0.2·μ, warned
    share, share of the map's rows of icy cells whose union μ̂ > 1.1·μ) of one run (complete
    graph, ideal radio, lanes merged in the map's cells)."""
    names = ", ".join(f'"{v}"' for v in liars)
    exp = experiment(
        seed, 45.0, N, "network.topology=complete", "network.radio=ideal", "map.by_lane=false",
        f"map.trim_sources={trim}", "record.interval_s=0.1",
        f'sensors.faults=[{{kind = "lying", vehicles = [{names}], value = 1.0}}]',
    )  # fmt: skip
    with RunFolder(tmp_path / f"s{seed}-f{trim}-{len(liars)}") as folder:
        summary = CoSimulation(exp, platoon(seed), folder).run(progress=False)
        out = folder.publish()
    vehicles = pd.read_parquet(out / "vehicles.parquet")
    assert set(vehicles.loc[vehicles["fault"] == "lying", "vehicle"]) == set(liars)
    ice = vehicles[vehicles["fault"].isna() & (vehicles["mu_true"] <= 0.3)]
    assert len(ice) > 1000 and ice["mu_coop"].notna().all()
    within = (ice["mu_coop"] - ice["mu_true"]).abs() <= 0.2 * ice["mu_true"]
    cells = pd.read_parquet(out / "map.parquet")
    icy = cells[cells["mu_true"] <= 0.3]
    painted = (icy["mu_union"] > 1.1 * icy["mu_true"]).mean()
    return float(within.mean()), float(summary["warned_share"]), float(painted)


def test_two_liars_claiming_dry_on_the_ice(tmp_path):
    runs = []
    for seed in SEEDS:
        trimmed, warned, painted_trimmed = honest_on_ice(tmp_path, seed, 2, LIARS)
        plain, _, painted_plain = honest_on_ice(tmp_path, seed, 0, LIARS)
        _, warned_clean, _ = honest_on_ice(tmp_path, seed, 2, ())
        runs.append((trimmed, warned, plain, warned_clean, painted_trimmed, painted_plain))
    trimmed, warned, plain, warned_clean, painted_trimmed, painted_plain = np.array(runs).T
    assert (trimmed >= 0.95).all()
    assert (plain < trimmed).all()
    assert (painted_plain > 0.2).all() and (painted_trimmed < painted_plain / 2).all()
    assert abs(warned.mean() - warned_clean.mean()) <= 0.1
