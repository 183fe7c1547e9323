"""The twin task: simulate the data set (or reuse the cached copy), summarise it, and the realism report.

:func:`run_twin` is the task of ``python -m copacc.cli.twin``: the summary tables (CSV) and
``example_events.png`` in the run folder, the number of events returned; with ``report=true``,
:func:`realism_report` measures the logs as real ACC and human driving data are measured
(:mod:`copacc.data.twin.realism`) and prints the numbers beside the references of
``conf/realism/default.yaml`` (``realism.csv`` / ``realism.md`` in the run folder).
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from copacc.data.twin.config import TwinConfigError
from copacc.run.data import build_twin_config

__all__ = ["run_twin", "realism_report"]

_log = logging.getLogger("copacc.twin")


def run_twin(cfg: DictConfig, run_dir: Path) -> int:
    """Simulate (or reuse) the data set, print and save its summary and example figure."""
    from copacc.data.twin.dataset import cached_dataset, simulate_dataset
    from copacc.data.twin.logger import read_twin_parquet
    from copacc.data.twin.summary import MODES, render_summary, summarize_events
    from copacc.plots import plot_twin_examples

    twin = build_twin_config(cfg)
    if cfg.out_dir:
        ds = simulate_dataset(twin, int(cfg.seed), Path(cfg.out_dir), n_jobs=int(cfg.n_jobs),
                              progress=bool(cfg.progress))
        reused = False
    else:
        ds, reused = cached_dataset(twin, int(cfg.seed), Path(cfg.cache_dir), n_jobs=int(cfg.n_jobs),
                                    progress=bool(cfg.progress), force=bool(cfg.force))
    _log.info("%s data set %s (fingerprint %s)", "reused cached" if reused else "simulated", ds.root,
              ds.fingerprint[:12])
    tables = summarize_events(ds.events)
    render_summary(tables, title=f"twin data set seed={cfg.seed}  ({ds.root})")
    run_dir.mkdir(parents=True, exist_ok=True)
    for name, df in tables.items():
        df.to_csv(run_dir / f"{name}.csv")
    ex = [ds.events[ds.events["mode"] == m].iloc[0] for m in MODES if (ds.events["mode"] == m).any()]
    ex = ex[: int(cfg.n_examples)]
    if ex and "parquet" in twin.logger.formats:
        import pandas as pd
        picked = pd.DataFrame(ex)
        logs = {t: read_twin_parquet(ds.root / "logs" / f"{t}.parquet") for t in picked["trip"].unique()}
        fig = plot_twin_examples(logs, picked, run_dir / "example_events.png")
        _log.info("example events figure: %s", fig)
    if cfg.get("report", False):
        if "parquet" not in twin.logger.formats:
            raise TwinConfigError("report=true measures the Parquet logs: twin.logger.formats must hold 'parquet'")
        realism_report(ds.root, cfg.realism, run_dir, progress=bool(cfg.progress))
    return len(ds.events)


def realism_report(root: Path, refs: DictConfig | dict, run_dir: Path, progress: bool = True) -> object:
    """Measure the data set at ``root``, print the realism table beside ``refs``; save ``realism.csv`` / ``.md``."""
    from omegaconf import OmegaConf

    from copacc.data.twin.realism import measure_dataset, realism_table
    from copacc.data.twin.summary import markdown_table, render_summary

    measured = measure_dataset(root, progress=progress)
    refs = OmegaConf.to_container(refs, resolve=True) if isinstance(refs, DictConfig) else refs
    table = realism_table(measured, refs)
    render_summary({"realism": table.drop(columns="source").set_index("quantity")},
                   title="realism: logs at 10 Hz, speed 1 s moving average, v > 15 m/s", width=150)
    n_out = int((table["verdict"] == "OUT OF BAND").sum())
    _log.info("realism: %d of %d banded quantities out of band; following: ACC %.0f s, human %.0f s; "
              "sources in realism.csv", n_out, int((table["verdict"] != "").sum()),
              measured["acc_following_s"], measured["human_following_s"])
    run_dir.mkdir(parents=True, exist_ok=True)
    table.to_csv(run_dir / "realism.csv", index=False)
    (run_dir / "realism.md").write_text(markdown_table(table))
    return table
