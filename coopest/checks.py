"""Checks of an experiment that need more than the config schema: files and convergence."""

from __future__ import annotations

from pathlib import Path

from coopest import SUMO_NETS_DIR
from coopest.config import Experiment
from coopest.errors import BadInput


def builtin_net_file(name: str) -> Path:
    """The .net.xml of a built-in network in sumo_nets/."""
    return SUMO_NETS_DIR / name / f"{name}.net.xml"


def check_experiment(exp: Experiment) -> None:
    """Raise BadInput (naming the key) for what `config.load` cannot see on its own."""
    s = exp.scenario
    if s.sumocfg is None and s.net_file is None and not builtin_net_file(s.net).is_file():
        raise BadInput(f"scenario.net: {builtin_net_file(s.net)}: network file missing")
