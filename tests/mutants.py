"""Mutation testing of the modules that decide the verdict: ``python -m tests.mutants`` (``make mutants``).

A *mutant* is the module with one small change a bug could make — a comparison flipped (``<`` for
``<=``, ``==`` for ``!=``), an arithmetic operator swapped (``+``/``-``, ``*``/``/``), a number moved by
one, a ``not`` dropped, ``and`` for ``or``, ``True`` for ``False``. Each mutant is loaded *in memory*
(an import hook serves the mutated code under the module's name; nothing on disk changes) in a
forked child of a process that has already imported the heavy third-party packages, and the module's
tests (its doctests and :data:`MODULES`, fast tier) run against it, stopping at the first failure. A mutant is
**killed** when a test fails (or the run passes its time limit), **survives** otherwise. Error
messages, log calls, docstrings and figure-drawing functions (``plot_*``) are not mutated (a different
message or line width is not a different verdict).

The twin data set of the tests is simulated once (``COPACC_TEST_CACHE``); the EventSet is rebuilt by
every mutant (``COPACC_TEST_FRESH_BUILD``), since a builder mutated in memory must not read a cache.

    python -m tests.mutants                          # every module of MODULES; docs/mutants/*.json + summary
    python -m tests.mutants --modules copacc/data/features.py --jobs 2
    python -m tests.mutants --list                   # the mutants, without running them
    python -m tests.mutants --survivors              # after new tests: only the stored survivors again

The results: ``docs/mutants/<module>.json`` (every mutant with its outcome) and the kill rates printed
and written to ``docs/mutants/summary.md``; docs/testing.md explains each survivor.
"""

from __future__ import annotations

import argparse
import ast
import copy
import importlib.abc
import importlib.util
import json
import logging
import os
import signal
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_log = logging.getLogger("mutants")

#: module (path from the checkout) -> its tests (fast tier)
MODULES: dict[str, list[str]] = {
    "copacc/evaluate/statistics.py": ["tests/evaluate/test_statistics_oracles.py", "tests/evaluate/test_statistics.py",
                                      "tests/evaluate/test_leaderboard.py", "tests/evaluate/test_fleet_stats.py"],
    "copacc/evaluate/splits.py": ["tests/evaluate/test_splits.py", "tests/evaluate/test_leakage.py",
                                  "tests/evaluate/test_protocol.py"],
    "copacc/evaluate/protocol.py": ["tests/evaluate/test_protocol_rules.py", "tests/evaluate/test_protocol_config.py", "tests/evaluate/test_protocol.py",
                                    "tests/evaluate/test_leakage.py",
                                    "tests/evaluate/test_zoo_protocol.py", "tests/evaluate/test_uncertainty_protocol.py"],
    "copacc/data/build.py": ["tests/data/test_build_rules.py", "tests/data/test_build_twin.py", "tests/data/test_build_bad_input.py",
                             "tests/data/test_bad_input_cases.py", "tests/data/test_build_resume.py"],
    "copacc/data/events.py": ["tests/data/test_events_rules.py", "tests/data/test_build_twin.py", "tests/data/test_bad_input_cases.py",
                              "tests/data/test_build_bad_input.py", "tests/data/test_features_profiles.py"],
    "copacc/data/features.py": ["tests/data/test_features_rules.py", "tests/data/test_features_profiles.py", "tests/data/test_build_twin.py",
                                "tests/data/test_build_bad_input.py"],
}
#: the third-party packages the parent imports before forking (the children inherit them)
PRELOAD = ("numpy", "pandas", "scipy.signal", "scipy.ndimage", "scipy.stats", "sklearn.ensemble", "sklearn.linear_model",
           "sklearn.cluster", "sklearn.metrics", "sklearn.model_selection", "pyarrow.parquet", "hydra", "omegaconf",
           "hypothesis", "pytest", "matplotlib.pyplot", "shap", "torch")

_CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq, ast.NotEq: ast.Eq,
        ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn, ast.NotIn: ast.In}
_BIN = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.FloorDiv: ast.Mult,
        ast.Pow: ast.Mult, ast.Mod: ast.Mult}
_SYM = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!=", ast.Is: "is",
        ast.IsNot: "is not", ast.In: "in", ast.NotIn: "not in", ast.Add: "+", ast.Sub: "-", ast.Mult: "*",
        ast.Div: "/", ast.FloorDiv: "//", ast.Pow: "**", ast.Mod: "%", ast.And: "and", ast.Or: "or"}


@dataclass
class Mutant:
    """One change: where (line, column), what (in words), and the outcome once run."""

    module: str
    index: int
    line: int
    col: int
    what: str
    source_line: str
    outcome: str = ""          #: killed | survived | timeout | error
    seconds: float = 0.0
    killer: str = ""           #: the first failing test


def _skipped_lines(tree: ast.AST) -> set[int]:
    """Lines of docstrings, raised errors, warnings and log calls, ``__all__``, annotations and figure-drawing
    functions (``plot_*``: a figure's geometry, not a number of the verdict): not mutated."""
    out: set[int] = set()

    def span(node: ast.AST) -> None:
        out.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name.startswith("plot_"):
            span(node)
        elif isinstance(node, ast.Raise):
            span(node)
        elif isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str):
            span(node)                                                       # docstrings
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and \
                isinstance(node.func.value, ast.Name) and node.func.value.id in ("_log", "logging", "warnings"):
            span(node)
        elif isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            span(node)
        elif isinstance(node, ast.JoinedStr):
            span(node)
    return out


def _candidates(tree: ast.AST) -> list[tuple[ast.AST, str, object]]:
    """(node, description, the change) for every mutable node outside the skipped lines."""
    skip = _skipped_lines(tree)
    annotations = {id(n) for node in ast.walk(tree) for n in ast.walk(getattr(node, "annotation", None) or ast.Pass())
                   if hasattr(node, "annotation")} | {id(n) for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)
                                                     and node.returns for n in ast.walk(node.returns)}
    out = []
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip or id(node) in annotations:
            continue
        if isinstance(node, ast.Compare):
            for i, op in enumerate(node.ops):
                if type(op) in _CMP:
                    out.append((node, f"{_SYM[type(op)]} -> {_SYM[_CMP[type(op)]]}", ("cmp", i)))
        elif isinstance(node, ast.BinOp) and type(node.op) in _BIN:
            out.append((node, f"{_SYM[type(node.op)]} -> {_SYM[_BIN[type(node.op)]]}", ("bin", None)))
        elif isinstance(node, ast.BoolOp):
            other = "or" if isinstance(node.op, ast.And) else "and"
            out.append((node, f"{_SYM[type(node.op)]} -> {other}", ("bool", None)))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.Not, ast.USub)):
            out.append((node, "not x -> x" if isinstance(node.op, ast.Not) else "-x -> x", ("unary", None)))
        elif isinstance(node, ast.Constant) and type(node.value) in (int, float, bool):
            v = node.value
            new = (not v) if isinstance(v, bool) else (v + 1)
            out.append((node, f"{v!r} -> {new!r}", ("const", new)))
    return out


class _Mutate(ast.NodeTransformer):
    """Apply the change ``how`` to the node at walk position ``target``."""

    def __init__(self, target: int, how: tuple[str, object]) -> None:
        self.target, self.how, self.pos = target, how, -1

    def generic_visit(self, node: ast.AST) -> ast.AST:
        return super().generic_visit(node)

    def visit(self, node: ast.AST) -> ast.AST:
        self.pos += 1
        if self.pos != self.target:
            return super().visit(node)
        kind, arg = self.how
        if kind == "cmp":
            node.ops[arg] = _CMP[type(node.ops[arg])]()
        elif kind == "bin":
            node.op = _BIN[type(node.op)]()
        elif kind == "bool":
            node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
        elif kind == "unary":
            return node.operand
        elif kind == "const":
            node.value = arg
        return node


def mutants_of(module: str) -> tuple[list[Mutant], list[tuple[int, tuple[str, object]]]]:
    """Every mutant of ``module`` (a path from the checkout) and how to make each (walk position, change)."""
    src = (ROOT / module).read_text()
    tree = ast.parse(src)
    order = {id(n): i for i, n in enumerate(_walk(tree))}
    lines = src.splitlines()
    muts, hows = [], []
    for k, (node, what, how) in enumerate(sorted(_candidates(tree), key=lambda c: (c[0].lineno, c[0].col_offset))):
        muts.append(Mutant(module, k, node.lineno, node.col_offset, what, lines[node.lineno - 1].strip()))
        hows.append((order[id(node)], how))
    return muts, hows


def _walk(tree: ast.AST) -> list[ast.AST]:
    """The nodes in the order :class:`_Mutate` visits them (depth first, as NodeTransformer recurses)."""
    out: list[ast.AST] = []

    def rec(node: ast.AST) -> None:
        out.append(node)
        for child in ast.iter_child_nodes(node):
            rec(child)
    rec(tree)
    return out


class _Serve(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """An import hook that serves compiled code ``code`` as module ``name`` (the mutant)."""

    def __init__(self, name: str, path: str, code: object) -> None:
        self.name, self.path, self.code = name, path, code

    def find_spec(self, fullname: str, path: object = None, target: object = None):
        if fullname != self.name:
            return None
        return importlib.util.spec_from_file_location(fullname, self.path, loader=self)

    def create_module(self, spec):
        return None

    def exec_module(self, module) -> None:
        exec(self.code, module.__dict__)


def _child(module: str, code: object | None, tests: list[str], result: Path) -> None:
    """In the forked child: serve the mutant, run the tests, write the outcome, exit."""
    import pytest
    serve = None if code is None else _Serve(module[:-3].replace("/", "."), str(ROOT / module), code)
    os.environ["COPACC_TEST_FRESH_BUILD"] = "1"
    os.chdir(ROOT)

    class First:
        failed = ""

        def pytest_configure(self, config) -> None:
            # ahead of pytest's assertion-rewriting import hook, which it puts first at start-up (it would
            # otherwise load the module from its file)
            if serve is not None:
                sys.meta_path.insert(0, serve)

        def pytest_runtest_logreport(self, report):
            if report.failed and not First.failed:
                First.failed = report.nodeid
    plugin = First()
    with tempfile.TemporaryDirectory() as tmp:
        rc = pytest.main([*tests, "-x", "-q", "-m", "not slow", "-p", "no:cacheprovider", "-p", "no:xdist",
                          "-o", "addopts=--strict-markers --doctest-modules", "--basetemp", tmp, "--no-header",
                          "-W", "ignore"],
                         plugins=[plugin])
    result.write_text(json.dumps({"rc": int(rc), "killer": First.failed}))
    os._exit(0)


def _run(module: str, code: object | None, tests: list[str], limit_s: float, scratch: Path, k: int) -> tuple[str, float, str]:
    """Fork, run, wait: (outcome, seconds, the first failing test)."""
    result = scratch / f"r{k}.json"
    t = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            _child(module, code, tests, result)
        finally:
            os._exit(3)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.perf_counter() - t > limit_s:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "timeout", time.perf_counter() - t, ""
        time.sleep(0.05)
    dt = time.perf_counter() - t
    if not result.is_file():
        return "error", dt, ""
    r = json.loads(result.read_text())
    result.unlink()
    if r["rc"] == 0:
        return "survived", dt, ""
    if r["rc"] == 1:
        return "killed", dt, r["killer"]
    return "error", dt, f"pytest exit {r['rc']}"


def _previous(module: str, out: Path, muts: list[Mutant]) -> dict[int, Mutant]:
    """The stored outcomes of ``module``'s mutants (``out/<module>.json``) that are not survivors, when
    they are of the same source (every mutant at the same place with the same change)."""
    f = out / (Path(module).stem + ".json")
    if not f.is_file():
        raise FileNotFoundError(f"{f}: no stored run of {module} (run it once without --survivors)")
    old = [Mutant(**m) for m in json.loads(f.read_text())]
    same = [(m.line, m.col, m.what, m.source_line) for m in old] == [(m.line, m.col, m.what, m.source_line) for m in muts]
    if not same:
        raise ValueError(f"{f}: the stored mutants are of another version of {module}; run it whole")
    return {m.index: m for m in old if m.outcome != "survived"}


def run_module(module: str, jobs: int, scratch: Path, limit: int | None, keep: dict[int, Mutant] | None = None
               ) -> list[Mutant]:
    """Run every mutant of ``module`` (``jobs`` at a time) after a baseline run that must pass; the
    mutants in ``keep`` (index -> stored result) are not run again."""
    tests = [module, *(t for t in MODULES[module] if (ROOT / t).is_file())]     # its doctests first
    base, t_base, _ = _run(module, None, tests, 3600, scratch, -1)
    if base != "survived":
        raise RuntimeError(f"{module}: its tests fail without any mutation ({base}); fix them first")
    muts, hows = mutants_of(module)
    if limit is not None:
        muts, hows = muts[:limit], hows[:limit]
    tree = ast.parse((ROOT / module).read_text())
    path = str(ROOT / module)
    _log.info("%s: %d mutants, tests %s (baseline %.1f s)", module, len(muts), tests, t_base)
    running: dict[int, tuple[int, float]] = {}
    pending = [i for i in range(len(muts)) if i not in (keep or {})]
    for i, m in (keep or {}).items():
        muts[i] = m

    def start(i: int) -> None:
        mutated = _Mutate(*hows[i]).visit(copy.deepcopy(tree))
        ast.fix_missing_locations(mutated)
        code = compile(mutated, path, "exec")
        pid = os.fork()
        if pid == 0:
            outcome = _run(module, code, tests, max(60.0, 8 * t_base), scratch, i)
            (scratch / f"o{i}.json").write_text(json.dumps(outcome))
            os._exit(0)
        running[pid] = (i, time.perf_counter())
    while pending or running:
        while pending and len(running) < jobs:
            start(pending.pop(0))
        pid, _ = os.wait()
        i, _t = running.pop(pid)
        f = scratch / f"o{i}.json"
        outcome, dt, killer = json.loads(f.read_text()) if f.is_file() else ("error", 0.0, "")
        muts[i].outcome, muts[i].seconds, muts[i].killer = outcome, round(dt, 1), killer
        done = sum(1 for m in muts if m.outcome)
        _log.info("[%d/%d] %s:%d %s: %s %s", done, len(muts), module, muts[i].line, muts[i].what, outcome, killer)
    return muts


def summary(results: dict[str, list[Mutant]]) -> str:
    """The kill rate per module (Markdown)."""
    lines = ["| module | mutants | killed | survived | kill rate |", "|---|---|---|---|---|"]
    for mod, muts in results.items():
        killed = sum(m.outcome in ("killed", "timeout") for m in muts)
        surv = sum(m.outcome == "survived" for m in muts)
        lines.append(f"| `{mod}` | {len(muts)} | {killed} | {surv} | {killed / max(len(muts), 1):.0%} |")
    return "\n".join(lines)


#: the block of docs/testing.md that holds the kill rates (written by :func:`write_summary`)
SUMMARY_BLOCK = ("<!-- mutants:summary -->", "<!-- /mutants:summary -->")


def stored_results(out: Path) -> dict[str, list[Mutant]]:
    """The stored results (``out/<module>.json``) of the modules of :data:`MODULES` that have one."""
    return {mod: [Mutant(**m) for m in json.loads(f.read_text())] for mod in MODULES
            if (f := out / (Path(mod).stem + ".json")).is_file()}


def write_summary(out: Path, page: Path = ROOT / "docs" / "testing.md") -> str:
    """Write the kill rates of every stored module to ``out/summary.md`` and into ``page``'s block."""
    table = summary(stored_results(out))
    (out / "summary.md").write_text(table + "\n")
    if page.is_file():
        text = page.read_text()
        a, b = text.find(SUMMARY_BLOCK[0]), text.find(SUMMARY_BLOCK[1])
        if a >= 0 and b > a:
            page.write_text(text[:a + len(SUMMARY_BLOCK[0])] + "\n" + table + "\n" + text[b:])
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--modules", nargs="*", default=list(MODULES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--limit", type=int, default=None, help="the first N mutants of each module only")
    ap.add_argument("--list", action="store_true", help="list the mutants, do not run them")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "mutants")
    ap.add_argument("--survivors", action="store_true",
                    help="run again only the mutants that survived in --out's stored results (after new tests)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.list:
        for mod in args.modules:
            for m in mutants_of(mod)[0]:
                print(f"{mod}:{m.line}: {m.what}    {m.source_line}")
        return
    for name in PRELOAD:
        try:
            __import__(name)
        except ImportError:
            pass
    os.environ.setdefault("COPACC_TEST_CACHE", str(Path(tempfile.gettempdir()) / "copacc-mutants-cache"))
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    with tempfile.TemporaryDirectory() as scratch:
        for mod in args.modules:
            keep = _previous(mod, args.out, mutants_of(mod)[0]) if args.survivors else None
            results[mod] = run_module(mod, args.jobs, Path(scratch), args.limit, keep)
            (args.out / (Path(mod).stem + ".json")).write_text(json.dumps([asdict(m) for m in results[mod]], indent=1))
    print(write_summary(args.out))


if __name__ == "__main__":
    main()
