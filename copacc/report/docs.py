"""Generated blocks of the documentation: figures that commands print, kept in step with the code.

A page marks a block ``<!-- gen:NAME -->`` … ``<!-- /gen:NAME -->``; :data:`GENERATORS` maps each
NAME to a :class:`Generator`: ``compute`` makes a *record* (plain JSON: the counts, the unrounded
floats) from the default twin data set and its EventSet, ``render`` turns a record into the block's
Markdown. ``python -m copacc.cli.docs`` (``make docs``) computes every record, stores it under
``docs/generated/<NAME>.json`` and rewrites every block of ``README.md`` and ``docs/*.md`` from it.

``tests/test_docs.py`` checks both steps: every committed block is the rendering of its stored record
(fast: no simulation), and (slow) the records the code computes now on the default twin equal the
stored ones under the determinism contract of :mod:`copacc.reproducibility` — counts, labels and
verdicts exactly, floats within the block's tolerance, never a CPU-dependent fingerprint. A number
that drifted from what the code prints is a failing test on any machine; a last bit that another
CPU computes differently is not.
Blocks named ``bench-*`` hold timings: the benchmark script named in the block writes them
(:func:`copacc.report.blocks.write_block`), ``make docs`` leaves them alone and the tests only check that they name their
command (a test never times anything). ``docs/results.md`` and the README's results table are written
by ``make results`` from the store.

Examples
--------
>>> record_path("twin-counts").as_posix()
'docs/generated/twin-counts.json'
>>> sorted(n for n, g in GENERATORS.items() if not g.data)[:1]
['architecture-imports']
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from copacc.report.blocks import blocks, fill, markdown_table, write_block
from copacc.reproducibility import DATA_ATOL, DATA_RTOL, METRIC_ATOL, METRIC_RTOL, compare_records

__all__ = ["GENERATORS", "Generator", "RECORDS_DIR", "blocks", "fill", "compute", "generate", "render",
           "markdown_table", "write_block", "frame_record", "record_frame", "record_path", "read_record",
           "write_record", "record_differences"]

#: where ``make docs`` stores the records of the data blocks, relative to the checkout
RECORDS_DIR = Path("docs") / "generated"


def frame_record(df: pd.DataFrame) -> dict[str, Any]:
    """A DataFrame as a JSON-able record (index, columns, rows of plain Python values; floats unrounded)."""
    def plain(v: Any) -> Any:
        if isinstance(v, (np.integer,)):
            return int(v)
        if isinstance(v, (float, np.floating)):
            return float(v)
        return v if isinstance(v, (int, str, bool)) or v is None else str(v)
    return {"index_name": df.index.name, "index": [plain(i) for i in df.index], "columns": [str(c) for c in df.columns],
            "data": [[plain(v) for v in row] for row in df.itertuples(index=False)]}


def record_frame(rec: Mapping[str, Any]) -> pd.DataFrame:
    """The DataFrame of :func:`frame_record` (object columns, so ints stay ints)."""
    df = pd.DataFrame(rec["data"], columns=rec["columns"], index=rec["index"], dtype=object)
    df.index.name = rec["index_name"]
    return df


def _twin_counts(ds: Any, es: Any) -> dict[str, Any]:
    from copacc.data.twin.summary import summarize_events
    return {"events_by_trip": frame_record(summarize_events(ds.events)["events_by_trip"]),
            "seed": int(ds.manifest["seed"])}


def _twin_counts_md(rec: Mapping[str, Any]) -> str:
    return markdown_table(record_frame(rec["events_by_trip"])) + f"\n\nSeed {rec['seed']}."


def _twin_peaks(ds: Any, es: Any) -> dict[str, Any]:
    from copacc.data.twin.summary import summarize_events
    return {"peak_accel_by_intent": frame_record(summarize_events(ds.events, decimals=None)["peak_accel_by_intent"])}


def _twin_peaks_md(rec: Mapping[str, Any]) -> str:
    df = record_frame(rec["peak_accel_by_intent"])
    return markdown_table(df.map(lambda v: round(v, 3) if isinstance(v, float) else v))


def _twin_realism(ds: Any, es: Any) -> dict[str, Any]:
    from copacc.data.twin.realism import measure_dataset
    return {"measured": {k: float(v) for k, v in sorted(measure_dataset(ds.root).items())}}


def _twin_realism_md(rec: Mapping[str, Any]) -> str:
    import yaml

    from copacc.data.twin.realism import realism_table
    from copacc.data.twin.summary import markdown_table as twin_table
    from copacc.paths import CONF_DIR
    refs = yaml.safe_load((CONF_DIR / "realism" / "default.yaml").read_text())
    return twin_table(realism_table(rec["measured"], refs))


def _eventset_features(ds: Any, es: Any) -> dict[str, Any]:
    s = es.summary(decimals=None)
    return {"features_by_mode": frame_record(s["features_by_mode"]), "n_events": int(es.n), "L": int(es.L)}


def _eventset_features_md(rec: Mapping[str, Any]) -> str:
    df = record_frame(rec["features_by_mode"])
    df = df.map(lambda v: round(v, 4) if isinstance(v, float) else v)
    return markdown_table(df) + f"\n\nEventSet: {rec['n_events']} events, L = {rec['L']}."


#: the rows of the paper-run block: (label, metric key, format)
_PAPER_ROWS = (("K (number of clusters)", "hybrid/train/k", "{:.0f}"),
               ("classifier accuracy, test part", "hybrid/test/all/accuracy", "{:.2%}"),
               ("classifier macro F1, test part", "hybrid/test/all/f1_macro", "{:.2%}"),
               ("classifier accuracy, 5-fold CV in the training part", "hybrid/cv/accuracy", "{:.2%}"),
               ("MSE overrides, centroid only", "hybrid/test/override/centroid_mse", "{:.4g}"),
               ("MSE overrides, centroid + decoder", "test/override/mse", "{:.4g}"),
               ("MSE overrides, oracle labels", "hybrid/test/override/oracle_mse", "{:.4g}"),
               ("MSE ratio decoder / centroid", "mse_ratio", "{:.3f}"),
               ("MAE overrides (m/s²)", "test/override/mae", "{:.4g}"),
               ("DTW overrides", "test/override/dtw", "{:.3g}"),
               ("Pearson r overrides", "test/override/corr", "{:.3f}"),
               ("peak-acceleration error overrides (m/s²)", "test/override/peak_accel_err", "{:.3f}"),
               ("ARI clusters vs twin intents (train)", "hybrid/train/ari_intent", "{:.3f}"))
#: metrics that are counts (compared exactly across machines)
_PAPER_COUNTS = ("hybrid/train/k",)


def _paper_run(ds: Any, es: Any) -> dict[str, Any]:
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from copacc.evaluate.protocol import run_protocol
    from copacc.paths import CONF_DIR
    from copacc.run.data import truth_intents
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["experiment=paper"])
    m = run_protocol(es, instantiate(cfg.model), instantiate(cfg.protocol), seed=0,
                     truth_intent=truth_intents(ds, es)).metrics
    m["mse_ratio"] = m["test/override/mse"] / m["hybrid/test/override/centroid_mse"]
    return {"metrics": {key: int(round(m[key])) if key in _PAPER_COUNTS else float(m[key])
                        for _, key, _ in _PAPER_ROWS}}


def _paper_run_md(rec: Mapping[str, Any]) -> str:
    from copacc.run.train import PAPER
    m = rec["metrics"]
    lines = ["| metric | this run | paper |", "|---|---|---|"]
    for label, key, fmt in _PAPER_ROWS:
        p = PAPER.get(key)
        lines.append(f"| {label} | {fmt.format(m[key])} | {'' if p is None else fmt.format(p)} |")
    return "\n".join(lines)


def _architecture_imports(ds: Any, es: Any) -> dict[str, Any]:
    from copacc.run.architecture import layer_table, upward_imports
    return {"table": layer_table(), "upward": list(upward_imports())}


def _architecture_imports_md(rec: Mapping[str, Any]) -> str:
    bad = rec["upward"]
    return rec["table"] + "\n\n" + ("Imports against the layers: none." if not bad else
                                     "Imports against the layers: " + "; ".join(bad) + ".")


def _architecture_layers(ds: Any, es: Any) -> dict[str, Any]:
    from copacc.run.architecture import layers_table
    return {"table": layers_table()}


def _architecture_sizes(ds: Any, es: Any) -> dict[str, Any]:
    from copacc.run.code_sizes import size_table
    return {"table": size_table()}


def _table_md(rec: Mapping[str, Any]) -> str:
    return rec["table"]


@dataclass(frozen=True)
class Generator:
    """One generated block: ``compute(twin data set, EventSet) -> record`` and ``render(record) -> Markdown``.

    ``data``: whether the record comes from the default twin (stored under :data:`RECORDS_DIR`, compared
    across machines within ``rtol`` / ``atol``); ``False``: computed from the source code alone, every
    time (the tests compare it exactly).
    """

    compute: Callable[[Any, Any], dict[str, Any]]
    render: Callable[[Mapping[str, Any]], str]
    data: bool = True
    rtol: float = DATA_RTOL
    atol: float = DATA_ATOL


#: block name -> its generator
GENERATORS: dict[str, Generator] = {
    "twin-counts": Generator(_twin_counts, _twin_counts_md),
    "twin-peaks": Generator(_twin_peaks, _twin_peaks_md),
    "twin-realism": Generator(_twin_realism, _twin_realism_md),
    "eventset-features": Generator(_eventset_features, _eventset_features_md),
    "paper-run": Generator(_paper_run, _paper_run_md, rtol=METRIC_RTOL, atol=METRIC_ATOL),
    "architecture-imports": Generator(_architecture_imports, _architecture_imports_md, data=False),
    "architecture-layers": Generator(_architecture_layers, _table_md, data=False),
    "architecture-sizes": Generator(_architecture_sizes, _table_md, data=False),
}


def record_path(name: str, root: Path = Path(".")) -> Path:
    """Where the stored record of block ``name`` lives (``docs/generated/<name>.json``)."""
    return Path(root) / RECORDS_DIR / f"{name}.json"


def read_record(name: str, root: Path = Path(".")) -> dict[str, Any]:
    """The stored record of block ``name``; a missing one is a FileNotFoundError naming ``make docs``."""
    p = record_path(name, root)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no stored record of the generated block {name!r}; run make docs")
    return json.loads(p.read_text())


def write_record(name: str, record: Mapping[str, Any], root: Path = Path(".")) -> Path:
    """Store ``record`` (floats written exactly: JSON round-trips a float64)."""
    p = record_path(name, root)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(record, indent=1, sort_keys=True, allow_nan=True) + "\n")
    return p


def render(name: str, record: Mapping[str, Any]) -> str:
    """The Markdown of block ``name`` from its record."""
    return GENERATORS[name].render(record).strip("\n")


def record_differences(name: str, stored: Mapping[str, Any], computed: Mapping[str, Any]) -> list[str]:
    """Where a computed record departs from the stored one beyond the block's tolerance (the contract of
    :mod:`copacc.reproducibility`)."""
    g = GENERATORS[name]
    return compare_records(stored, computed, rtol=g.rtol, atol=g.atol, path=name)


def compute(names: set[str], ds: Any, es: Any) -> dict[str, dict[str, Any]]:
    """The records of the generators ``names`` on the data (``bench-*`` blocks are skipped: benchmarks write
    them; an unknown name is a ValueError naming the known ones)."""
    names = {n for n in names if not n.startswith("bench-")}
    unknown = names - set(GENERATORS)
    if unknown:
        raise ValueError(f"unknown generated block(s) {sorted(unknown)}; known: {sorted(GENERATORS)}")
    return {n: GENERATORS[n].compute(ds, es) for n in sorted(names)}


def generate(names: set[str], ds: Any, es: Any) -> dict[str, str]:
    """The Markdown of the generators ``names`` computed on the data (see :func:`compute`)."""
    return {n: render(n, rec) for n, rec in compute(names, ds, es).items()}
