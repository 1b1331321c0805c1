"""Shared test fixtures."""

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parent.parent

# Every run (local or CI) draws the same Hypothesis examples and keeps no example database, so
# a property either fails for everyone or for no one; the deadline only catches a hung
# example (the slow ones, SDPs and simulations, set deadline=None themselves).
settings.register_profile("coopest", derandomize=True, database=None, deadline=10_000)
settings.load_profile("coopest")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The files marked `long` first, otherwise the collection order: with `-n` the workers
    take files in this order (pyproject: --no-loadscope-reorder), so the fixtures that run a
    study start at once, side by side, instead of last with nothing left to run beside them."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)


def run_cli(
    *args: str, cwd: Path | None = None, timeout: float = 600
) -> subprocess.CompletedProcess:
    """Run `coopest ARGS` in a fresh interpreter (one libsumo per process)."""
    return subprocess.run(
        [sys.executable, "-m", "coopest.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        timeout=timeout,
    )


def make_city_scenario(scen: Path) -> Path:
    """A SUMO scenario coopest did not design: a netgenerate grid with traffic lights,
    gzipped, cars and trucks from randomTrips.py, no lane friction set anywhere."""
    import gzip

    from coopest.sim import nets

    scen.mkdir(parents=True)
    grid = [nets.binary("netgenerate"), "--grid", "--grid.number", "4", "--grid.length", "150",
            "--default.lanenumber", "2", "--tls.guess", "true", "-o", "grid.net.xml"]  # fmt: skip
    nets.run_tool(grid, scen)
    for prefix, vclass in (("car", "passenger"), ("truck", "truck")):
        trips = [*nets.tool("randomTrips.py"), "-n", "grid.net.xml", "-o", f"{prefix}.trips.xml",
                 "--prefix", prefix, "--vehicle-class", vclass, "--period", "0.8", "--end", "120",
                 "--seed", "7", "--validate"]  # fmt: skip
        nets.run_tool(trips, scen)
    with (scen / "grid.net.xml").open("rb") as src, gzip.open(scen / "grid.net.xml.gz", "wb") as gz:
        gz.write(src.read())
    (scen / "grid.net.xml").unlink()
    (scen / "city.sumocfg").write_text(
        '<configuration><input><net-file value="grid.net.xml.gz"/>'
        '<route-files value="car.trips.xml,truck.trips.xml"/></input>'
        '<processing><time-to-teleport value="20"/></processing></configuration>'
    )
    return scen / "city.sumocfg"


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture
def drawn(monkeypatch) -> dict:
    """The report's figures by file name, captured as they are saved."""
    from coopest import report

    figures = {}
    monkeypatch.setattr(
        report, "FIGURE_HOOKS", [lambda fig, path: figures.update({path.name: fig})]
    )
    return figures
