"""Sweep grid expansion and point seeds (coopest.sweep.expand, point_seed): no SUMO."""

import numpy as np
import pytest

from coopest import config
from coopest.errors import BadInput
from coopest.sweep import axis_keys, expand, point_seed


def sweep_of(*overrides: str) -> config.Experiment:
    return config.load(None, ["scenario.duration_s=5", *overrides])


def test_grid_is_the_cartesian_product_in_file_order_times_the_seeds():
    exp = sweep_of(
        "sweep.seeds=[7, 3]",
        'sweep."fleet.density_veh_per_km"=[10, 20]',
        'sweep."network.range_m"=[100, 200, 300]',
    )
    points = expand(exp)
    assert len(points) == 2 * 3 * 2
    assert axis_keys(exp.sweep) == ["fleet.density_veh_per_km", "network.range_m"]
    combos = [(p.values["fleet.density_veh_per_km"], p.values["network.range_m"]) for p in points]
    assert combos[::2] == [(d, r) for d in (10, 20) for r in (100, 200, 300)]  # last axis fastest
    assert [p.replicate for p in points[:2]] == [7, 3]
    assert points[5].run_id == "p002-seed3" and points[5].index == 2
    for p in points:
        assert p.experiment.fleet.density_veh_per_km == p.values["fleet.density_veh_per_km"]
        assert p.experiment.network.range_m == p.values["network.range_m"]
        assert p.experiment.scenario.seed == p.seed
        assert p.experiment.sweep == config.SweepConfig()  # a point is a plain run


def test_point_seed_is_the_documented_seed_sequence_draw():
    for replicate, g in [(1, 0), (1, 5), (42, 3)]:
        spawned = np.random.SeedSequence(replicate).spawn(g + 1)[g]
        expected = int(spawned.generate_state(1)[0]) & 0x7FFFFFFF
        assert point_seed(replicate, g) == expected
    seeds = {point_seed(r, g) for r in range(5) for g in range(50)}
    assert len(seeds) == 250  # distinct streams
    assert point_seed(3, 0, paired=True) == point_seed(3, 9, paired=True) != point_seed(4, 0, True)


def test_paired_points_share_the_seed_of_their_replicate():
    exp = sweep_of("sweep.seeds=[1, 2]", "sweep.paired=true", 'sweep."fleet.penetration"=[0.5, 1]')
    seeds = {(p.index, p.replicate): p.seed for p in expand(exp)}
    assert seeds[(0, 1)] == seeds[(1, 1)] != seeds[(0, 2)] == seeds[(1, 2)]


def test_compound_axis_sets_its_keys_together():
    exp = sweep_of(
        'sweep."consensus.scheme,consensus.weighting"=[["paper", "plain"], '
        '["diffusion", "information"]]'
    )
    points = expand(exp)
    assert [(p.experiment.consensus.scheme, p.experiment.consensus.weighting) for p in points] == [
        ("paper", "plain"),
        ("diffusion", "information"),
    ]
    assert points[0].replicate == exp.scenario.seed  # no seeds: scenario.seed is the replicate


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ('sweep."scenario.seed"=[1, 2]', "sweep.scenario.seed"),
        ('sweep."fleet.nope"=[1, 2]', "fleet.nope"),
        ('sweep."fleet.vehicles,network.degree"=[[5]]', "fleet.vehicles,network.degree"),
        ('sweep."fleet.penetration"=[0.5, 2.0]', "sweep point p001-seed1"),
        ("sweep.seeds=[1, 1]", "sweep.seeds"),
    ],
)
def test_bad_sweeps_name_the_key_or_point(override, message):
    with pytest.raises(BadInput) as err:
        expand(sweep_of(override))
    assert message in str(err.value) and "\n" not in str(err.value)
