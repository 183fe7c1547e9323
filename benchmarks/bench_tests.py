"""Benchmark: ``make test`` (the fast tier) cold, at a base commit and at HEAD, side by side in one run.

    python benchmarks/bench_tests.py                     # base ece253f (before issue 26) against HEAD
    python benchmarks/bench_tests.py --base <rev> --head <rev> --readme

Each revision is checked out into a temporary git worktree and gets its own small virtual environment
that reuses the project venv's installed packages (a ``.pth`` line) with that worktree's copacc
installed editable on top, so both run the locked dependencies and only the code differs. Then each
runs the fast tier exactly as its own ``make test`` does (the pytest line of its Makefile's ``test``
recipe, e.g. ``pytest -m "not slow" -q -n 2``; ruff is not timed),
*cold*: no pytest cache, a fresh temporary folder, and an empty numba cache (``NUMBA_CACHE_DIR``: the
kernels that tslearn, sktime and copacc compile are compiled again, as on a fresh install). Wall time,
the test counts and the ratio are printed; ``--readme`` writes the block ``gen:bench-tests`` of
``docs/testing.md``; the rows go to ``benchmarks/results/tests.csv``.

The two runs share the machine with nothing else of this script's; a loaded machine slows both.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import append_rows, markdown
from _revisions import checkout, clean_env, git

ROOT = Path(__file__).resolve().parents[1]
_log = logging.getLogger("bench_tests")


def _counts(out: str) -> dict[str, int]:
    last = [ln for ln in out.splitlines() if re.search(r"\d+ (passed|failed)", ln)]
    found = dict((k, int(n)) for n, k in re.findall(r"(\d+) (passed|failed|skipped|xfailed|errors?|deselected)",
                                                     last[-1] if last else ""))
    return {k: found.get(k, 0) for k in ("passed", "failed", "skipped", "xfailed")}


def make_test_args(makefile: Path, workers: int) -> list[str]:
    """The pytest arguments of the revision's own ``make test`` recipe (``$(TEST_WORKERS)`` filled in).

    >>> import tempfile
    >>> f = Path(tempfile.mkdtemp()) / "Makefile"
    >>> _ = f.write_text('test: x\\n\\t$(PY) -m pytest -m "not slow" -q -n $(TEST_WORKERS) --dist worksteal\\n')
    >>> make_test_args(f, 2)
    ['-m', 'not slow', '-q', '-n', '2', '--dist', 'worksteal']
    """
    import shlex
    text = makefile.read_text()
    m = re.search(r"^test:.*\n((?:\t.*\n)+)", text, re.M)
    line = next((ln for ln in (m.group(1).splitlines() if m else []) if "-m pytest" in ln), None)
    if line is None:
        raise ValueError(f"{makefile}: no `$(PY) -m pytest ...` line in the recipe of `test`")
    return [a.replace("$(TEST_WORKERS)", str(workers)) for a in shlex.split(line.split("-m pytest", 1)[1])]


def measure(rev: str, scratch: Path, workers: int) -> dict[str, object]:
    """Check ``rev`` out, make its venv, run its fast tier cold; the row of the table."""
    with checkout(rev, scratch) as (tree, py):
        env = clean_env(NUMBA_CACHE_DIR=str(scratch / f"numba-{rev}"),
                        COPACC_SHARED_DATA=str(ROOT.parent / "shared" / "data"))
        cmd = [str(py), "-m", "pytest", *make_test_args(tree / "Makefile", workers), "-p", "no:cacheprovider",
               "--basetemp", str(scratch / f"tmp-{rev}")]
        _log.info("%s: %s", rev, " ".join(cmd[1:]))
        t = time.perf_counter()
        r = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t
    if r.returncode not in (0, 1):
        raise RuntimeError(f"{rev}: pytest exited {r.returncode}: {r.stdout[-2000:]}{r.stderr[-2000:]}")
    return {"revision": rev, "commit": git("rev-parse", "--short", rev), "wall_s": round(wall, 1), **_counts(r.stdout)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="ece253f", help="the revision to compare against (default: before issue 26)")
    ap.add_argument("--head", default="HEAD")
    ap.add_argument("--workers", type=int, default=2, help="pytest-xdist workers (make test: 2)")
    ap.add_argument("--readme", action="store_true", help="write the gen:bench-tests block of docs/testing.md")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    scratch = Path(tempfile.mkdtemp(prefix="copacc-bench-tests-"))
    try:
        rows = [measure(rev, scratch, args.workers) for rev in (args.base, args.head)]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    base, head = rows
    ratio = head["wall_s"] / base["wall_s"]
    for r in rows:
        r["ratio"] = round(r["wall_s"] / base["wall_s"], 2)
    cpu = os.cpu_count()
    append_rows("tests", [{**r, "cpu": cpu, "date": time.strftime("%Y-%m-%d")} for r in rows])
    table = markdown(rows)
    print(table)
    print(f"make test cold: {head['wall_s']} s at {head['commit']} against {base['wall_s']} s at {base['commit']} "
          f"(ratio {ratio:.2f})")
    if args.readme:
        sys.path.insert(0, str(ROOT))
        from copacc.report.blocks import write_block
        body = (f"Measured by `python benchmarks/bench_tests.py --base {args.base} --head {args.head} --readme` "
                f"({cpu} cores; cold: no pytest cache, an empty numba cache, {args.workers} xdist workers):\n\n"
                f"{table}\n\nRatio HEAD / base: {ratio:.2f}.")
        write_block(ROOT / "docs" / "testing.md", "bench-tests", body)


if __name__ == "__main__":
    main()
