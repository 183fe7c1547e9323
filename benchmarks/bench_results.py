"""Speed of the default leaderboard from scratch: every configuration trained, nothing reused.

Runs the sweep of ``make results`` (:data:`copacc.run.results.DEFAULT_CONFIGS`, protocol cv 5 × 3, the
default twin, joblib with 2 processes) into a scratch MLflow store and data cache, then prints and
writes (``benchmarks/results/bench_results.md``) the sweep's wall time and, per job, where the time
went. ``--configs`` / ``--extra`` narrow it for a quick check.

    python benchmarks/bench_results.py
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from _results import RESULTS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", nargs="*", default=None)
    ap.add_argument("--extra", nargs="*", default=[])
    args = ap.parse_args()
    from copacc.run import results as res
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["COPACC_MLRUNS"] = str(Path(tmp) / "mlruns")
        os.environ["COPACC_CACHE"] = str(Path(tmp) / "cache")
        configs = args.configs or list(res.DEFAULT_CONFIGS)
        t = time.perf_counter()
        wall = res.run_default_sweep(configs, extra=[*args.extra, f"hydra.sweep.dir={tmp}/sweep"])
        page = res.write_results(Path(tmp) / "docs", None)
        speed = page.read_text().split("## Speed", 1)[1].split("Reproduce the timing", 1)[0].strip()
        text = (f"# Default leaderboard from scratch\n\n{len(configs)} configurations; simulation of the twin "
                f"included (cold cache). Total {time.perf_counter() - t:.0f} s, sweep {wall:.0f} s.\n\n{speed}\n")
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "bench_results.md").write_text(text)


if __name__ == "__main__":
    main()
