"""Mutation testing of the numerical core (run by hand, not in CI: a full run takes hours).

    .venv/bin/pip install cosmic-ray==8.7.0
    nice -n 15 .venv/bin/python benchmarks/mutation.py [--module PATH ...] [--out DIR] [--again]

Every module listed in benchmarks/mutation.toml is mutated one mutant at a time by cosmic-ray
(pinned to COSMIC_RAY), which writes the mutant to the file on disk and runs the module's unit
tests (listed there too) against it: a failing test, or one slower than the module's timeout,
kills the mutant. The checkout is never touched: the tree is copied to DIR/tree (default
results/mutation/tree) and the copy is mutated and tested (PYTHONPATH puts it first).

Why on disk: the physics and estimation formulas marked @jitable are also compiled by numba into
the on-board kernel, whose cache is keyed by a fingerprint of their source. A mutant on disk
changes the fingerprint, so the kernel is compiled from the mutant (each mutant's tests get a
fresh copy of a numba cache warmed on the unmutated code). mutmut 3 instead swaps each function
for a trampoline that picks the mutant at run time, which numba cannot compile.

Writes DIR/report.md and DIR/summary.json: per module and package the mutants, killed (of them
by timeout), survivors listed as equivalent in mutation.toml (with the reason) and the others,
each with the lines it changed, ready to be killed by a test or listed. Exit status 1 when a
survivor is not listed.

--module restricts the run to some modules (files or package folders). --again re-runs only the
survivors of DIR's sessions against the current tests (the mutated sources must be unchanged).
--sample N runs N mutants of each module drawn at random (seeded by --sample-seed, default 1),
for a module whose full run would take too long: the report gives the killed share of the
sample with its 95 % interval, and its survivors are listed as in a full run.
"""

import argparse
import ast
import json
import math
import os
import random
import re
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import time
import tomllib
from collections import Counter
from importlib import metadata
from pathlib import Path

COSMIC_RAY = "8.7.0"
ROOT = Path(__file__).resolve().parent.parent
CONFIG = Path(__file__).with_suffix(".toml")
PACKAGES = ("physics", "estimation", "network", "consensus", "control")
PYTEST = ["-x", "-q", "-p", "no:cacheprovider", "-o", "addopts=", "--no-header"]
WARM_CACHE = "COOPEST_MUTATION_NUMBA_CACHE"  # env: the numba cache each mutant's tests start from
ANNOTATION = "in a type annotation"
NOT_DRAWN = "not in the sample"
_NOT_COPIED = (".git", ".venv", "results", "build", "*.egg-info", "__pycache__", ".*_cache")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--module", nargs="+", default=[], help="modules or package folders")
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "mutation")
    parser.add_argument("--again", action="store_true", help="re-run the survivors only")
    parser.add_argument("--sample", type=int, help="run N mutants of each module, drawn at random")
    parser.add_argument("--sample-seed", type=int, default=1)
    parser.add_argument("--pytest", nargs="+", help=argparse.SUPPRESS)  # a mutant's test command
    args = parser.parse_args()
    if args.pytest:
        return run_tests(args.pytest)
    try:
        installed = metadata.version("cosmic-ray")
    except metadata.PackageNotFoundError:
        installed = None
    if installed != COSMIC_RAY:
        print(f"cosmic-ray {COSMIC_RAY} is needed: pip install cosmic-ray=={COSMIC_RAY}")
        return 2
    config = tomllib.loads(CONFIG.read_text())
    modules = selected(config["tests"], args.module)
    out = args.out.resolve()
    tree, sessions = out / "tree", out / "sessions"
    env = {**os.environ, "PYTHONPATH": str(tree), "PYTHONDONTWRITEBYTECODE": "1"}
    env[WARM_CACHE] = str(out / "numba-cache")
    start = time.perf_counter()
    if args.again:
        changed = [m for m in modules if (tree / m).read_bytes() != (ROOT / m).read_bytes()]
        if changed:
            print(
                f"{changed[0]} changed since the sessions in {out} were made: run without --again"
            )
            return 2
        shutil.rmtree(tree / "tests")
        shutil.copytree(
            ROOT / "tests", tree / "tests", ignore=shutil.ignore_patterns("__pycache__")
        )
    else:
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(ROOT, tree, ignore=shutil.ignore_patterns(*_NOT_COPIED))
        sessions.mkdir()
    warm_up(modules, config["tests"], tree, env)
    results = {}
    for module in modules:
        session = sessions / (module.replace("/", ".") + ".sqlite")
        if args.again:
            forget_survivors(session)
        else:
            init_session(module, config, session, tree, env)
            if args.sample is not None:
                draw_sample(session, args.sample, args.sample_seed)
        tick = time.perf_counter()
        cosmic_ray("cosmic-ray", "exec", session.with_suffix(".toml"), session, tree=tree, env=env)
        results[module] = outcomes(session, tree, env)
        counts = Counter(r["outcome"] for r in results[module])
        print(f"{module}: {dict(counts)} in {time.perf_counter() - tick:.0f} s", flush=True)
    summary = summarise(results, config.get("equivalent", []), time.perf_counter() - start)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "report.md").write_text(report(summary))
    print(report(summary))
    return 1 if summary["total"]["survived"] else 0


def selected(tests: dict[str, list[str]], wanted: list[str]) -> list[str]:
    """The configured modules, in file order, that are or lie in one of `wanted` (all if none)."""
    chosen = [m for m in tests if not wanted or any(m.startswith(w.rstrip("/")) for w in wanted)]
    if not chosen:
        sys.exit(f"--module: none of {' '.join(wanted)} is in {CONFIG.name}")
    return chosen


def warm_up(modules: list[str], tests: dict[str, list[str]], tree: Path, env: dict) -> None:
    """Run every test file the modules use once on the unmutated tree: they must pass (else
    every mutant would count as killed), and they leave the numba cache the mutants start from."""
    files = list(dict.fromkeys(f for m in modules for f in tests[m]))
    Path(env[WARM_CACHE]).mkdir(parents=True, exist_ok=True)
    warm = {**env, "NUMBA_CACHE_DIR": env[WARM_CACHE]}
    run = subprocess.run([sys.executable, "-m", "pytest", *PYTEST, *files], cwd=tree, env=warm)
    if run.returncode:
        sys.exit("the unmutated tree fails its tests: fix them before mutation testing")


def init_session(module: str, config: dict, session: Path, tree: Path, env: dict) -> None:
    """A cosmic-ray session of `module` with its tests, operators and timeout (from the time
    its tests take unmutated with a cold numba cache: a mutant's kernel is compiled anew)."""
    tests = config["tests"][module]
    with tempfile.TemporaryDirectory() as cold:
        tick = time.perf_counter()
        subprocess.run([sys.executable, __file__, "--pytest", *tests], cwd=tree, check=True,
                       env={**env, WARM_CACHE: cold}, stdout=subprocess.DEVNULL)  # fmt: skip
        baseline = time.perf_counter() - tick
    timeout = max(config["min_timeout_s"], config["timeout_factor"] * baseline)
    # cosmic-ray has no list of operators to use, only patterns of those to skip
    skip = "(?!core/(?:" + "|".join(config["operators"]) + ")$)"
    session.with_suffix(".toml").write_text(
        "[cosmic-ray]\n"
        f"module-path = {json.dumps(module)}\n"
        f"timeout = {timeout:.0f}\n"
        "excluded-modules = []\n"
        f"test-command = {json.dumps(' '.join([sys.executable, __file__, '--pytest', *tests]))}\n"
        '[cosmic-ray.distributor]\nname = "local"\n'
        f"[cosmic-ray.filters.operators-filter]\nexclude-operators = [{json.dumps(skip)}]\n"
    )
    cosmic_ray("cosmic-ray", "init", session.with_suffix(".toml"), session, tree=tree, env=env)
    cosmic_ray("cr-filter-operators", session, session.with_suffix(".toml"), tree=tree, env=env)
    skip_annotations(session, tree / module)


def skip_annotations(session: Path, module: Path) -> None:
    """Mark the mutants inside type annotations as skipped, as mutmut does not make them: they
    are never evaluated (`from __future__ import annotations`) or only break the import."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    source = module.read_text()
    lines = source.splitlines()

    def position(line: int, byte: int) -> tuple[int, int]:  # ast counts bytes, cosmic-ray chars
        return line, len(lines[line - 1].encode()[:byte].decode())

    spans = [
        (position(a.lineno, a.col_offset), position(a.end_lineno, a.end_col_offset))
        for node in ast.walk(ast.parse(source))
        for a in (
            [getattr(node, "returns", None), getattr(node, "annotation", None)]
            if isinstance(node, ast.FunctionDef | ast.arg | ast.AnnAssign)
            else []
        )
        if a is not None
    ]
    with use_db(session, WorkDB.Mode.open) as db:
        for item in list(db.pending_work_items):
            start = tuple(item.mutations[0].start_pos)
            if any(lo <= start < hi for lo, hi in spans):
                result = WorkResult(output=ANNOTATION, worker_outcome=WorkerOutcome.SKIPPED)
                db.set_result(item.job_id, result)


def draw_sample(session: Path, size: int, seed: int) -> None:
    """Keep `size` of the session's mutants, drawn uniformly (a seeded generator over the
    mutants in a fixed order: operator, then occurrence); mark the others skipped."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    with use_db(session, WorkDB.Mode.open) as db:
        items = sorted(
            db.pending_work_items,
            key=lambda i: (i.mutations[0].operator_name, i.mutations[0].occurrence),
        )
        keep = set(random.Random(seed).sample(range(len(items)), min(size, len(items))))
        for k, item in enumerate(items):
            if k not in keep:
                result = WorkResult(output=NOT_DRAWN, worker_outcome=WorkerOutcome.SKIPPED)
                db.set_result(item.job_id, result)


def run_tests(tests: list[str]) -> int:
    """A mutant's test command: pytest on `tests`, with a fresh copy of the warm numba cache."""
    import pytest

    with tempfile.TemporaryDirectory() as cache:
        shutil.copytree(os.environ[WARM_CACHE], cache, dirs_exist_ok=True)
        os.environ["NUMBA_CACHE_DIR"] = cache  # before the tests import numba
        return int(pytest.main([*PYTEST, *tests]))


def cosmic_ray(tool: str, *args, tree: Path, env: dict) -> str:
    """cosmic-ray's output; when it fails, its own error output is shown before the exit. (An
    interrupted `exec` continues where it stopped when run again in the tree with this
    script's PYTHONPATH and COOPEST_MUTATION_NUMBA_CACHE.)"""
    command = [str(Path(sys.executable).with_name(tool)), *map(str, args)]
    done = subprocess.run(command, cwd=tree, env=env, capture_output=True)
    if done.returncode:
        sys.stderr.write(done.stderr.decode(errors="replace")[-4000:])
        raise SystemExit(f"{' '.join(command)} (in {tree}) exited with {done.returncode}")
    return done.stdout


def forget_survivors(session: Path) -> None:
    """Drop the survivors' results so that `cosmic-ray exec` runs them again."""
    with sqlite3.connect(session) as db:
        db.execute("DELETE FROM work_results WHERE test_outcome = 'SURVIVED'")


def outcomes(session: Path, tree: Path, env: dict) -> list[dict]:
    """One record per mutant that ran: where, the operator, the lines before and after, and
    the outcome (killed, timeout, survived, incompetent)."""
    records = []
    dump = cosmic_ray("cosmic-ray", "dump", session, tree=tree, env=env).decode()
    for line in dump.splitlines():
        item, result = json.loads(line)
        if result is None or result["worker_outcome"] == "no-test":
            continue
        (mutation,) = item["mutations"]
        if result["worker_outcome"] == "skipped":
            if result["output"] == NOT_DRAWN:
                records.append({"module": mutation["module_path"], "outcome": "not_drawn"})
            continue
        before, after = changed_lines(result["diff"] or "")
        outcome = result["test_outcome"]
        if outcome == "killed" and result["output"] == "timeout":
            outcome = "timeout"
        records.append({
            "module": mutation["module_path"],
            "line": mutation["start_pos"][0],
            "operator": mutation["operator_name"].removeprefix("core/"),
            "source": before,
            "mutant": after,
            "outcome": outcome,
        })  # fmt: skip
    drawn = sorted(
        (r for r in records if r["outcome"] != "not_drawn"),
        key=lambda r: (r["line"], r["operator"], r["mutant"]),
    )
    return drawn + [r for r in records if r["outcome"] == "not_drawn"]


def changed_lines(diff: str) -> tuple[str, str]:
    """The removed and the added lines of a mutant's diff, whitespace runs as one space."""
    removed = [s[1:] for s in diff.splitlines() if s.startswith("-") and not s.startswith("---")]
    added = [s[1:] for s in diff.splitlines() if s.startswith("+") and not s.startswith("+++")]
    return tuple(re.sub(r"\s+", " ", " / ".join(s)).strip() for s in (removed, added))


def summarise(results: dict[str, list[dict]], equivalents: list[dict], seconds: float) -> dict:
    """Counts per module, package and in total. A survivor that matches a listed equivalent
    (module, source, mutant) counts as equivalent; listed equivalents that a test kills, or that
    no mutant matches any more (the source changed), are reported."""
    killed, not_found = [], []
    for e in equivalents:
        if e["module"] not in results:
            continue
        same = [
            r
            for r in results[e["module"]]
            if (r.get("source"), r.get("mutant")) == (e["source"], e["mutant"])
        ]
        if not same:
            not_found.append(e)
        elif any(r["outcome"] != "survived" for r in same):
            killed.append(e)
        for r in same:
            if r["outcome"] == "survived":
                r["outcome"], r["why"] = "equivalent", e["why"]
    modules = {
        m: add([tally(rs)]) | {"survivors": [r for r in rs if r["outcome"] == "survived"]}
        for m, rs in results.items()
    }
    packages = {}
    for p in PACKAGES:
        inside = [c for m, c in modules.items() if m.startswith(f"coopest/{p}/")]
        if inside:
            packages[p] = add(inside)
    return {
        "tool": f"cosmic-ray {COSMIC_RAY}",
        "wall_time_s": round(seconds),
        "total": add(list(modules.values())),
        "packages": packages,
        "modules": modules,
        "equivalent": [r | {"module": m} for m, rs in results.items() for r in rs if "why" in r],
        "listed_but_killed": killed,
        "listed_but_not_found": not_found,
    }


OUTCOMES = ("killed", "timeout", "equivalent", "survived", "incompetent")


def tally(records: list[dict]) -> dict:
    counts = Counter(r["outcome"] for r in records)
    return {k: counts[k] for k in (*OUTCOMES, "not_drawn")}


def add(tallies: list[dict]) -> dict:
    """Sum of tallies, with the killed share: (killed + timeout) / (mutants − equivalent), of
    the mutants run (all of them, or a sample: `not_drawn` were not run), and its 95 % Wilson
    interval when it is a sample's."""
    total = {k: sum(t[k] for t in tallies) for k in (*OUTCOMES, "not_drawn")}
    total["mutants"] = sum(total[k] for k in OUTCOMES)
    killed = total["killed"] + total["timeout"]
    judged = max(total["mutants"] - total["equivalent"], 1)
    total["killed_share"] = killed / judged
    total["killed_share_95"] = wilson(killed, judged) if total["not_drawn"] else None
    return total


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a share k/n."""
    p, z2 = k / n, z * z / n
    centre, half = (p + z2 / 2) / (1 + z2), z * math.sqrt(p * (1 - p) / n + z2 / (4 * n)) / (1 + z2)
    return centre - half, centre + half


def report(summary: dict) -> str:
    rows = [("**all**", summary["total"])]
    rows += [(f"**{p}**", c) for p, c in summary["packages"].items()]
    rows += list(summary["modules"].items())
    lines = [
        f"# Mutation testing ({summary['tool']}, {summary['wall_time_s'] / 3600:.1f} h)",
        "",
        "| | mutants | killed | (timeout) | equivalent | survived | incompetent | killed share |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, c in rows:
        mutants, share = f"{c['mutants']}", f"{100 * c['killed_share']:.1f} %"
        if c["not_drawn"]:  # a sample: of how many, and the share's interval
            mutants += f" of {c['mutants'] + c['not_drawn']} (a random sample)"
            share += " [{:.1f}, {:.1f}]".format(*(100 * x for x in c["killed_share_95"]))
        lines.append(
            f"| {name} | {mutants} | {c['killed'] + c['timeout']} | {c['timeout']} | "
            f"{c['equivalent']} | {c['survived']} | {c['incompetent']} | {share} |"
        )
    lines += ["", "## Survivors (kill them with a test, or list them as equivalent)", ""]
    for module, c in summary["modules"].items():
        for r in c.get("survivors", []):
            lines.append(
                f"- {module}:{r['line']} {r['operator']}: `{r['source']}` → `{r['mutant']}`"
            )
    lines += ["", "## Equivalent", ""]
    for r in summary["equivalent"]:
        lines.append(f"- {r['module']}:{r['line']}: `{r['source']}` → `{r['mutant']}`: {r['why']}")
    for title, key in (("Listed as equivalent but killed", "listed_but_killed"),
                       ("Listed as equivalent but not found", "listed_but_not_found")):  # fmt: skip
        if summary[key]:
            lines += ["", f"## {title}", ""]
            lines += [f"- {e['module']}: `{e['source']}` → `{e['mutant']}`" for e in summary[key]]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
