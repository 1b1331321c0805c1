"""Checks of an experiment that need more than the config schema: files, rates, convergence."""

from __future__ import annotations

from pathlib import Path

from coopest import SUMO_NETS_DIR
from coopest.config import Experiment
from coopest.errors import BadInput


def builtin_net_file(name: str) -> Path:
    """The .net.xml of a built-in network in sumo_nets/."""
    return SUMO_NETS_DIR / name / f"{name}.net.xml"


def steps_per(period_s: float, step_s: float, key: str) -> int:
    """SUMO steps in one period; BadInput naming `key` unless the period is a multiple of Δt."""
    steps = period_s / step_s
    if round(steps) < 1 or abs(steps - round(steps)) > 1e-9:
        raise BadInput(
            f"{key}: period {period_s:g} s is not a whole multiple of scenario.step_length_s "
            f"= {step_s:g} s"
        )
    return round(steps)


def check_experiment(exp: Experiment) -> None:
    """Raise BadInput (naming the key) for what `config.load` cannot see on its own."""
    s = exp.scenario
    if s.sumocfg is None and s.net_file is None and not builtin_net_file(s.net).is_file():
        raise BadInput(f"scenario.net: {builtin_net_file(s.net)}: network file missing")
    dt = s.step_length_s
    steps_per(1.0 / exp.network.beacon_hz, dt, "network.beacon_hz")
    steps_per(exp.record.interval_s, dt, "record.interval_s")
    if exp.consensus.scheme == "paper":
        steps_per(1.0 / exp.consensus.window_hz, 1.0 / exp.network.beacon_hz, "consensus.window_hz")
    if exp.network.topology != "range":
        _check_fixed_topology(exp)


def _check_fixed_topology(exp: Experiment) -> None:
    """Paper eqs. 5–7 on the fixed graph over the fleet (refused when W cannot converge)."""
    from coopest.consensus.weights import check_fixed_topology
    from coopest.network.graph import fixed_topology

    n = exp.fleet.vehicles
    if n == 0:
        return  # the graph is over whoever is connected; each round is checked as it comes
    check_fixed_topology(fixed_topology(exp.network, n, strict=True), exp.consensus)
