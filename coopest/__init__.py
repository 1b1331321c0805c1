"""coopest: cooperative road-friction estimation by connected vehicles, co-simulated on SUMO."""

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

try:
    __version__ = version("coopest")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+source"

PROJECT_ROOT = Path(__file__).resolve().parent.parent
SUMO_NETS_DIR = PROJECT_ROOT / "sumo_nets"
EXPERIMENTS_DIR = PROJECT_ROOT / "experiments"
DEFAULT_EXPERIMENT = EXPERIMENTS_DIR / "icy_highway.toml"
