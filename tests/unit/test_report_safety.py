"""The safety section of a sweep report (model.md §13) on synthetic sweep rows."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from coopest import report
from coopest.report import fig_liars, fig_safety, mean_interval, safety_rates, safety_table


def rows(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    frames = []
    for penetration in (0.0, 0.5, 1.0):
        for advisory in (False, True):
            n = 5
            frames.append(
                pd.DataFrame(
                    {
                        "fleet.penetration": penetration,
                        "advisory.enabled": advisory,
                        "collisions_lane": rng.poisson(4, n),
                        "conflicts_ttc": rng.poisson(9, n),
                        "conflicts_drac": rng.poisson(7, n),
                        "vehicle_km": rng.uniform(900, 1100, n),
                        "vehicle_hours": rng.uniform(9, 11, n),
                        "warned_share": rng.uniform(0, 1, n),
                        "warn_lead_s_median": rng.uniform(0, 30, n),
                        "travel_time_mean_s": rng.uniform(40, 60, n),
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def test_the_interval_is_students_t_interval_of_the_mean():
    values = pd.Series([3.0, 5.0, 4.0, 8.0, np.nan])
    mean, low, high = mean_interval(values)
    v = values.dropna()
    expected = stats.t.interval(0.95, len(v) - 1, loc=v.mean(), scale=stats.sem(v))
    assert mean == pytest.approx(v.mean())
    assert (low, high) == pytest.approx(expected)
    assert np.isnan(mean_interval(pd.Series([2.0]))[1])


def test_rates_per_million_vehicle_km_and_one_row_per_grid_point(tmp_path):
    data = safety_rates(rows())
    np.testing.assert_allclose(
        data["collisions_per_mvkm"], data["collisions_lane"] / data["vehicle_km"] * 1e6
    )
    np.testing.assert_allclose(data["mean_speed_kmh"], data["vehicle_km"] / data["vehicle_hours"])
    table = safety_table(data, ["advisory.enabled"])
    assert len(table) == 6 and (table["runs"] == 5).all()
    point = data[(data["fleet.penetration"] == 0.5) & data["advisory.enabled"]]
    row = table[(table["fleet.penetration"] == 0.5) & table["advisory.enabled"]].iloc[0]
    assert row["conflicts_ttc_per_mvkm"] == pytest.approx(point["conflicts_ttc_per_mvkm"].mean())
    assert row["conflicts_ttc_per_mvkm_low"] < row["conflicts_ttc_per_mvkm"]
    png = fig_safety(table, ["advisory.enabled"], tmp_path / "safety.png")
    assert png == "safety.png" and (tmp_path / png).stat().st_size > 0


def liar_rows(seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    grid = [(f, share) for f in (0, 1, 2) for share in (0.0, 0.1, 0.2)]
    return pd.DataFrame(
        [
            {
                "trim_sources": float(f),
                "liar_fraction": share,
                "honest_ice_within20": rng.uniform(0.95, 1.0),
                "honest_ice_mae": rng.uniform(0.0, 0.01),
                "warned_share": rng.uniform(0.8, 1.0),
            }
            for f, share in grid
            for _ in range(4)
        ]
    )


def test_the_liars_figure_draws_the_mean_and_interval_of_every_grid_point(tmp_path, drawn):
    """Each panel has one line per F through the per-(F, share) means over the seeds, with
    error bars of the Student t 95 % half-width (model.md §15)."""
    data = liar_rows()
    assert fig_liars(data, tmp_path / "liars.png") == "liars.png"
    axes = drawn["liars.png"].axes
    assert len(axes) == len(report.LIAR_PANELS)
    for ax, (column, *_) in zip(axes, report.LIAR_PANELS, strict=True):
        lines = [
            np.asarray(line.get_xydata()) for line in ax.get_lines() if line.get_marker() == "o"
        ]
        assert len(lines) == 3  # F = 0, 1, 2
        for f, xy in zip((0, 1, 2), lines, strict=True):
            point = data[data["trim_sources"] == f]
            means = point.groupby("liar_fraction")[column].mean()
            np.testing.assert_allclose(xy[:, 0], 100 * means.index.to_numpy())
            np.testing.assert_allclose(xy[:, 1], means.to_numpy())
            values = point[point["liar_fraction"] == 0.2][column]
            half = stats.t.ppf(0.975, len(values) - 1) * stats.sem(values)
            caps = [c for c in ax.collections if len(c.get_segments()) == 3]
            tops = {round(float(seg[1, 1]), 12) for c in caps for seg in c.get_segments()}
            assert round(float(means.loc[0.2] + half), 12) in tops


def test_a_run_without_connected_vehicles_leaves_the_low_friction_error_of_the_others():
    """A penetration-0 run has no estimates: its (empty) error by surface must not turn the
    sweep's columns into objects (`coopest report` failed on such a sweep)."""
    rows_of_run = pd.DataFrame(
        {"mu_true": [0.1, 0.1, 0.9], "mu_local": [0.2, 0.0, 0.9], "mu_coop": [0.1, 0.1, 0.8]}
    )
    empty = rows_of_run.iloc[:0]
    by_surface = pd.concat(
        [
            report.error_by_surface(empty).reset_index().assign(run="p0"),
            report.error_by_surface(rows_of_run).reset_index().assign(run="p1"),
        ],
        ignore_index=True,
    )
    low = report.low_mu_error(by_surface)
    assert list(low.index) == ["p1"]
    assert low.loc["p1", "rmse_ice_local"] == pytest.approx(0.1)
    assert low.loc["p1", "rmse_ice_coop"] == pytest.approx(0.0)
