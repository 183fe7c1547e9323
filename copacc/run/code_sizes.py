"""How long copacc's modules and functions are, read from the source, against the project's limits.

The limits are the style's: a module holds one concept in about :data:`MODULE_LINES` lines, a function
fits in :data:`FUNCTION_LINES`. What is longer is listed in :data:`OVER_LIMIT` with a one-line reason;
``tests/test_architecture.py`` fails on an oversized module or function without a reason and on a
reason whose code is back under the limit, and ``make docs`` renders :func:`size_table` into
``docs/architecture.md`` (nothing typed there).

A module's size is its line count; a function's the lines from its ``def`` to its last line, its
docstring left out (the numpydoc text and example the style asks for are not code to hold in one's
head), decorators too; nested functions count inside their parent, methods are named ``Class.method``.
Nothing is imported: the source is parsed with :mod:`ast`.

Examples
--------
>>> s = sizes()
>>> sorted(set(s["kind"]))
['function', 'module']
>>> bool(s.set_index("name").loc["run/code_sizes.py::size_table", "lines"] <= FUNCTION_LINES)
True
>>> unexplained(), stale_reasons()
([], [])
"""

from __future__ import annotations

import ast
from pathlib import Path

import pandas as pd

__all__ = ["MODULE_LINES", "FUNCTION_LINES", "OVER_LIMIT", "sizes", "over_limit", "unexplained", "stale_reasons",
           "size_table"]

#: the longest module and function without a reason, in lines
MODULE_LINES = 400
FUNCTION_LINES = 80

#: what is over the limit, and why: ``<path under copacc/>`` for a module, ``<path>::<qualified name>``
#: for a function. "to split" marks debt the structure issue (32) has not paid yet, not a reason to keep it
OVER_LIMIT: dict[str, str] = {
    # -- the simulator: one time step switches many state arrays at once -------------------------------
    "data/twin/kernel.py": "the numba step loop and the plain functions it calls, compiled together",
    "data/twin/kernel.py::_episode": "the compiled episode loop, one function so that its ~40 state scalars "
                                     "stay locals (helpers would need them packed into arrays)",
    "data/twin/simulate.py": "the NumPy step loop (the reference of the compiled one) and its batch result",
    "data/twin/simulate.py::simulate_batch": "the NumPy step loop: phase transitions, the wish, the override "
                                             "and the pedals switch ~40 state arrays at once",
    # -- one concept each, a little past the mark ------------------------------------------------------
    "evaluate/statistics.py": "the leaderboard's statistics: intervals, paired tests, Holm, ranks, Friedman",
    "evaluate/protocol.py": "the two protocols (paper split, repeated CV): splits, fits, nested classifier CV, result",
    "tracking/runs.py": "MLflow runs: start, end, find; params, metrics, tags, datasets",
    "run/predict.py": "the prediction task: model loading, compatibility check, scoring, summary, tracking",
    "zoo/k_selection.py": "the K selectors: silhouette stability, best silhouette, BIC, gap, fixed",
    "zoo/probabilistic.py": "the two probabilistic baselines (GPR, GMR) on shared PCA scores",
}


def _docstring_lines(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """How many lines the docstring of ``fn`` takes (0 without one)."""
    first = fn.body[0] if fn.body else None
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        return first.end_lineno - first.lineno + 1
    return 0


def _functions(tree: ast.Module) -> list[tuple[str, int]]:
    """(qualified name, lines) of every function and method of a module, nested ones included."""
    out: list[tuple[str, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = prefix + child.name
                out.append((name, child.end_lineno - child.lineno + 1 - _docstring_lines(child)))
                visit(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                visit(child, prefix + child.name + ".")
            else:
                visit(child, prefix)
    visit(tree, "")
    return out


def sizes(root: Path | None = None) -> pd.DataFrame:
    """Every module and function of copacc (``root``: the package folder) with its length.

    Returns a frame of ``kind`` (``module`` / ``function``), ``name`` (the key of :data:`OVER_LIMIT`)
    and ``lines``, modules first, each kind by name."""
    from copacc.run.architecture import _root
    root = _root() if root is None else Path(root)
    rows = []
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        if rel.startswith("conf/"):
            continue
        src = p.read_text(encoding="utf-8")
        rows.append(("module", rel, len(src.splitlines())))
        rows += [("function", f"{rel}::{name}", n) for name, n in _functions(ast.parse(src, filename=str(p)))]
    return pd.DataFrame(rows, columns=["kind", "name", "lines"]).sort_values(["kind", "name"], ascending=[False, True],
                                                                             ignore_index=True)


def over_limit(root: Path | None = None, reasons: dict[str, str] | None = None) -> pd.DataFrame:
    """The modules and functions past their limit, longest first per kind, with ``limit`` and ``reason``
    (empty where :data:`OVER_LIMIT`, or ``reasons``, has none)."""
    reasons = OVER_LIMIT if reasons is None else reasons
    s = sizes(root)
    s["limit"] = s["kind"].map({"module": MODULE_LINES, "function": FUNCTION_LINES})
    s = s[s["lines"] > s["limit"]].copy()
    s["reason"] = s["name"].map(lambda n: reasons.get(n, ""))
    return s.sort_values(["kind", "lines"], ascending=[False, False], ignore_index=True)


def unexplained(root: Path | None = None, reasons: dict[str, str] | None = None) -> list[str]:
    """``"<name>: <lines> lines (limit <n>)"`` for each oversized module or function without a reason."""
    o = over_limit(root, reasons)
    return [f"{r.name}: {r.lines} lines (limit {r.limit})" for r in o.itertuples() if not r.reason]


def stale_reasons(root: Path | None = None, reasons: dict[str, str] | None = None) -> list[str]:
    """The keys of :data:`OVER_LIMIT` (or ``reasons``) that name nothing oversized any more."""
    reasons = OVER_LIMIT if reasons is None else reasons
    return sorted(set(reasons) - set(over_limit(root, reasons)["name"]))


def size_table(root: Path | None = None) -> str:
    """The Markdown table of :func:`over_limit` and a line of counts (the generated block of
    docs/architecture.md)."""
    o = over_limit(root)
    lines = ["| module or function | lines | limit | why |", "|---|---|---|---|"]
    lines += [f"| `{r.name}` | {r.lines} | {r.limit} | {r.reason or '**no reason given**'} |" for r in o.itertuples()]
    debt = sum(r.reason.startswith("to split") for r in o.itertuples())
    lines += ["", f"Over the limit: {(o['kind'] == 'module').sum()} modules and {(o['kind'] == 'function').sum()} "
              f"functions, {debt} of them marked to split."]
    return "\n".join(lines)
