"""The boundaries of docs/architecture.md, checked on the code itself."""

import ast
import inspect
import re
import subprocess
import sys

import pytest

from coopest.consensus.schemes import SCHEMES, Scheme
from coopest.scripted import ScriptedTraffic
from coopest.traffic import Traffic
from tests.conftest import ROOT

CORE = ("physics", "estimation", "network", "consensus", "mapping", "control")
PACKAGE = ROOT / "coopest"


def imports_of(path) -> set[str]:
    """Modules a source file imports at run time (not under `if TYPE_CHECKING:`)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    type_checking = {
        id(node)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and ast.unparse(block.test) == "TYPE_CHECKING"
        for node in ast.walk(block)
    }
    found = set()
    for node in ast.walk(tree):
        if id(node) in type_checking:
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
    return found


@pytest.mark.parametrize("package", CORE)
def test_the_numerical_core_imports_neither_the_config_nor_the_cli_errors(package):
    code = (
        f"import sys, coopest.{package}, importlib, pkgutil\n"
        f"for m in pkgutil.walk_packages(coopest.{package}.__path__, 'coopest.{package}.'):\n"
        "    importlib.import_module(m.name)\n"
        "print(sorted(k for k in sys.modules if k in ('coopest.config', 'coopest.errors')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_only_coopest_sim_talks_to_sumo_and_only_report_draws():
    for path in PACKAGE.rglob("*.py"):
        imported = {name.split(".")[0] for name in imports_of(path)}
        relative = path.relative_to(PACKAGE).as_posix()
        if not relative.startswith("sim/"):
            assert not imported & {"libsumo", "traci", "sumolib"}, relative
        if relative != "report.py":
            assert "matplotlib" not in imported, relative


@pytest.mark.parametrize("source", ["coopest.sim.sumo.SumoSimulation", "ScriptedTraffic"])
def test_both_traffic_sources_have_the_traffic_interface(source):
    if source == "ScriptedTraffic":
        cls = ScriptedTraffic
    else:
        from coopest.sim.sumo import SumoSimulation as cls
    members = [m for m in Traffic.__dict__ if not m.startswith("_")]
    assert members
    for name in members:
        expected = inspect.signature(getattr(Traffic, name))
        got = inspect.signature(getattr(cls, name))
        assert list(got.parameters) == list(expected.parameters), (source, name)


# numpy's functions that it computes with CPU-specific code (on AVX-512 machines its own exp and
# log, Intel's SVML for the others; elsewhere the C library): their last bits differ by machine
CPU_DEPENDENT = {
    "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "power", "float_power", "cbrt",
    "sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh",
    "arcsinh", "arccosh", "arctanh",
}  # fmt: skip


def test_what_enters_the_tables_is_computed_alike_on_every_cpu():
    """The tables of a run are the same on every machine (a sweep's points run wherever a worker
    is): outside the report, coopest calls the C library's functions (math, or the compiled
    ufuncs of physics/numeric.py), never numpy's CPU-dispatched ones (docs/results.md)."""
    for path in PACKAGE.rglob("*.py"):
        relative = path.relative_to(PACKAGE).as_posix()
        if relative == "report.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.Attribute)
                and node.attr in CPU_DEPENDENT
                and isinstance(node.value, ast.Name)
                and node.value.id == "np"
            ):
                raise AssertionError(f"{relative}:{node.lineno}: np.{node.attr}")


def test_every_scheme_is_registered_with_the_whole_interface():
    members = [m for m in Scheme.__dict__ if not m.startswith("_")]
    for name, cls in SCHEMES.items():
        for member in (*members, "of"):
            assert callable(getattr(cls, member, None)), (name, member)


def test_no_file_points_outside_the_repository():
    """The project stands alone: its docs say what a user needs, nothing cites design notes
    that are not in it."""
    files = subprocess.run(
        ["git", "ls-files"], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout.split()
    names = ("SP" + "EC", "BACK" + "GROUND", "CLI-AND-" + "RESULTS")  # (not found in this file)
    outside = re.compile("|".join([r"\.\./" + "shared", *(rf"\b{n}\b" for n in names)]))
    offending = []
    for name in files:
        path = ROOT / name
        if path.suffix in {".png", ".parquet", ".gz"} or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        offending += [f"{name}:{m.group()}" for m in outside.finditer(text)]
    assert offending == []
