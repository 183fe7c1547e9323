"""Benchmark: the counterfactual validation plus the closed loop on the default twin data (target: 2 minutes).

    python benchmarks/bench_personalise.py          # seed 0, the default config (hybrid + MLP, all baselines)

The twin data set and its EventSet are built (or reused from the cache) first and not timed: the
budget is for the two tasks on data already there, as after ``make run``. Each task runs as its
command would (``copacc.cli.validate`` / ``copacc.cli.closed_loop``), in this process, into the MLflow
experiment ``bench-personalise``. Appends to benchmarks/results/personalise.csv and prints the rows
and a Markdown table with the stages of each task.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from _results import append_rows, markdown

ROOT = Path(__file__).resolve().parents[1]



def main() -> None:
    logging.basicConfig(level=logging.WARNING)
    from hydra import compose, initialize_config_dir

    from copacc.paths import CONF_DIR
    from copacc.run.closed_loop import run_closed_loop
    from copacc.run.data import get_eventset
    from copacc.run.validate import run_validation
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("validate", overrides=["experiment_name=bench-personalise", "progress=false"])
    get_eventset(cfg, quiet=True)                 # warm the cache: not part of the budget
    t = time.perf_counter()
    v = run_validation(cfg, Path("outputs/bench-personalise"))
    t_v = time.perf_counter() - t
    t = time.perf_counter()
    c = run_closed_loop(cfg, Path("outputs/bench-personalise"))
    t_c = time.perf_counter() - t
    row = {"validate_s": round(t_v, 1), "closed_loop_s": round(t_c, 1), "total_s": round(t_v + t_c, 1),
           **{f"validate_{k}_s": round(x, 1) for k, x in v.timings.items()},
           **{f"closed_loop_{k}_s": round(x, 1) for k, x in c.timings.items()},
           "controllers": len(c.controllers), "overtakes": int(c.metrics["closed_loop/generic/n_overtakes"])}
    append_rows("personalise", [row])
    print(row)
    table = markdown([row])
    print(table)
    from copacc.report.blocks import write_block
    write_block(ROOT / "docs" / "validation.md", "bench-personalise",
                f"Measured by `python benchmarks/bench_personalise.py` (default twin, seed 0, data cached; "
                f"{time.strftime('%Y-%m-%d')}, this 2-core machine): validation {t_v:.0f} s + closed loop {t_c:.0f} s "
                f"= **{t_v + t_c:.0f} s** ({len(c.controllers)} controllers x {row['overtakes']} overtakes, one batch).\n\n"
                + table)


if __name__ == "__main__":
    main()
