"""Cooperation schemes end to end on the estimation core (plant, sensors, LSPI, radio,
consensus) with scripted manoeuvres, the seed paper's set-up (no traffic model involved)."""

import numpy as np
import pytest

from coopest import config
from coopest.loop import CoSimulation
from coopest.scripted import ScriptedTraffic

G = 9.81
RING = ["network.topology=ring", "network.degree=2", "network.radio=ideal"]
PAPER = ["consensus.scheme=paper", "consensus.weights=constant", "consensus.alpha=0.3",
         "consensus.weighting=plain", "consensus.link_filter=none"]  # fmt: skip
DIFFUSION_INFO = ["consensus.scheme=diffusion", "consensus.weights=metropolis",
                  "consensus.weighting=information", "consensus.link_filter=none"]  # fmt: skip
# The paper's speed source: ∫a_meas dt with GNSS corrections, tuned to σ(v error) ≈ 5 mm/s
NOISY_SPEED = ["sensors.speed_source=integrated_accel", "sensors.gnss_sigma=0.015"]


def weaving(mu: float, n: int, seed: int, duration_s: float, *overrides: str) -> CoSimulation:
    """n vehicles on a road of peak friction mu, each braking and accelerating sinusoidally at
    up to 0.8·μ·g (4 s period, random phases)."""
    exp = config.load(
        None,
        [f"scenario.duration_s={duration_s}", f"scenario.seed={seed}", f"fleet.vehicles={n}",
         *overrides],
    )  # fmt: skip
    phase = np.random.default_rng(seed).uniform(0.0, 2 * np.pi, n)
    traffic = ScriptedTraffic(
        0.1,
        lambda t: 0.8 * mu * G * np.sin(2 * np.pi * t / 4.0 + phase),
        x0=np.zeros(n),
        v0=np.full(n, 25.0),
        mu=(mu,),
    )
    cosim = CoSimulation(exp, traffic)
    cosim.run(progress=False)
    return cosim


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_paper_scheme_beats_individual_estimation_with_noisy_speed(seed):
    """Paper Fig. 5b: N = 5 on a ring lattice of degree 2, constant edge weights: the
    cooperative Je is below the individual (LSPI alone) Je for most agents."""
    cosim = weaving(0.3, 5, seed, 40.0, *RING, *PAPER, *NOISY_SPEED)
    je_local, je_coop = cosim.fleet["je_local"], cosim.fleet["je_coop"]
    assert np.count_nonzero(je_coop < je_local) >= 4, (je_local, je_coop)
    assert je_coop.mean() < 0.9 * je_local.mean()


@pytest.mark.parametrize("seed", [1, 2])
def test_information_diffusion_beats_the_paper_scheme_on_a_slippery_road(seed):
    """SPEC §7: the windowed scheme pays for its window delay and its resets; adapt-then-
    combine on the information pair does not."""
    paper = weaving(0.3, 5, seed, 20.0, *RING, *PAPER)
    diffusion = weaving(0.3, 5, seed, 20.0, *RING, *DIFFUSION_INFO)
    assert diffusion.fleet["je_coop"].mean() < 0.7 * paper.fleet["je_coop"].mean()


def mixed_road(link_filter: str, weighting: str) -> tuple[np.ndarray, np.ndarray]:
    """Five vehicles on dry road (μ 0.9) and five on ice (μ 0.1) 200–400 m apart, all in
    radio range, all braking at 0.9·μ_ice·g. Returns (cooperative θ̂, θ_true) at the end."""
    n = 10
    exp = config.load(
        None,
        ["scenario.duration_s=12", f"fleet.vehicles={n}", "network.radio=ideal",
         f"consensus.link_filter={link_filter}", f"consensus.weighting={weighting}"],
    )  # fmt: skip
    x0 = np.r_[np.linspace(700.0, 800.0, 5), np.linspace(1000.0, 1100.0, 5)]
    traffic = ScriptedTraffic(
        0.1, lambda t: np.full(n, -0.9 * 0.1 * G), x0, np.full(n, 10.0), (0.9, 0.1), (950.0,)
    )
    cosim = CoSimulation(exp, traffic)
    cosim.run(progress=False)
    assert np.all(traffic.x[:5] < 950.0) and np.all(x0[5:] > 950.0)  # nobody changed stretch
    return cosim.coop.estimate(cosim.fleet.columns), np.r_[np.full(5, 1.0), np.full(5, 9.0)]


def test_same_segment_links_keep_icy_vehicles_right_where_plain_consensus_biases_them():
    """SPEC §7 (mixed road): road condition is local."""
    theta, truth = mixed_road("same_segment", "information")
    np.testing.assert_allclose(theta[5:], truth[5:], rtol=0.05)
    theta_plain, _ = mixed_road("none", "plain")
    assert np.all(np.abs(theta_plain[5:] - truth[5:]) > 0.3 * truth[5:])
