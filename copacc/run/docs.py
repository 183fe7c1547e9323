"""Generated blocks of the documentation: figures that commands print, kept in step with the code.

A page marks a block ``<!-- gen:NAME -->`` … ``<!-- /gen:NAME -->``; :data:`GENERATORS` maps each
NAME to a function of the default twin data set and its EventSet that returns the block's Markdown.
``python -m copacc.cli.docs`` (``make docs``) rewrites every block of ``README.md`` and ``docs/*.md``;
``tests/test_docs.py`` recomputes them from the test session's default data and fails when a
committed block differs — a number that drifted from what the code prints is a failing test.
Blocks named ``bench-*`` hold timings: the benchmark script named in the block writes them
(:func:`write_block`), ``make docs`` leaves them alone and the tests only check that they name their
command (a test never times anything). ``docs/results.md`` and the README's results table are written
by ``make results`` from the store.

Examples
--------
>>> blocks("a <!-- gen:x -->\\nold\\n<!-- /gen:x --> b")
{'x': 'old'}
>>> fill("a <!-- gen:x -->\\nold\\n<!-- /gen:x --> b", {"x": "new"})
'a <!-- gen:x -->\\nnew\\n<!-- /gen:x --> b'
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["GENERATORS", "blocks", "fill", "generate", "markdown_table", "write_block"]

_BLOCK = re.compile(r"<!-- gen:([a-z0-9_-]+) -->\n(.*?)\n?<!-- /gen:\1 -->", re.S)


def markdown_table(df: pd.DataFrame, index: bool = True, floatfmt: str = "{:.3g}") -> str:
    """A DataFrame as a Markdown table (floats by ``floatfmt``)."""
    d = df.reset_index() if index else df
    fmt = lambda v: floatfmt.format(v) if isinstance(v, (float, np.floating)) else str(v)
    lines = ["| " + " | ".join(map(str, d.columns)) + " |", "|" + "---|" * len(d.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in d.itertuples(index=False)]
    return "\n".join(lines)


def _twin_counts(ds: Any, es: Any) -> str:
    from copacc.data.twin.summary import summarize_events
    t = summarize_events(ds.events)["events_by_trip"]
    return markdown_table(t) + f"\n\nData set fingerprint `{ds.fingerprint[:12]}` (seed 0)."


def _twin_peaks(ds: Any, es: Any) -> str:
    from copacc.data.twin.summary import summarize_events
    return markdown_table(summarize_events(ds.events)["peak_accel_by_intent"])


def _twin_realism(ds: Any, es: Any) -> str:
    import yaml

    from copacc.data.twin.realism import measure_dataset, realism_table
    from copacc.data.twin.summary import markdown_table as twin_table
    from copacc.paths import CONF_DIR
    refs = yaml.safe_load((CONF_DIR / "realism" / "default.yaml").read_text())
    return twin_table(realism_table(measure_dataset(ds.root), refs))


def _eventset_features(ds: Any, es: Any) -> str:
    s = es.summary()
    return markdown_table(s["features_by_mode"]) + f"\n\nEventSet: {es.n} events, L = {es.L}; fingerprint `{es.fingerprint}`."


def _paper_run(ds: Any, es: Any) -> str:
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from copacc.evaluate.protocol import run_protocol
    from copacc.paths import CONF_DIR
    from copacc.run.data import truth_intents
    from copacc.run.train import PAPER
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["experiment=paper"])
    m = run_protocol(es, instantiate(cfg.model), instantiate(cfg.protocol), seed=0,
                     truth_intent=truth_intents(ds, es)).metrics
    m["mse_ratio"] = m["test/override/mse"] / m["hybrid/test/override/centroid_mse"]
    rows = [("K (number of clusters)", "hybrid/train/k", "{:.0f}"),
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
            ("ARI clusters vs twin intents (train)", "hybrid/train/ari_intent", "{:.3f}")]
    lines = ["| metric | this run | paper |", "|---|---|---|"]
    for label, key, fmt in rows:
        p = PAPER.get(key)
        lines.append(f"| {label} | {fmt.format(m[key])} | {'' if p is None else fmt.format(p)} |")
    return "\n".join(lines)


#: block name -> generator(twin data set, its EventSet) -> Markdown
def _architecture_imports(ds: Any, es: Any) -> str:
    from copacc.run.architecture import layer_table, upward_imports
    bad = upward_imports()
    return layer_table() + "\n\n" + ("Imports against the layers: none." if not bad else
                                      "Imports against the layers: " + "; ".join(bad) + ".")


GENERATORS: dict[str, Callable[[Any, Any], str]] = {
    "twin-counts": _twin_counts, "twin-peaks": _twin_peaks, "twin-realism": _twin_realism,
    "eventset-features": _eventset_features,
    "paper-run": _paper_run,
    "architecture-imports": _architecture_imports,
}


def blocks(text: str) -> dict[str, str]:
    """The generated blocks of a page: name -> content."""
    return {m.group(1): m.group(2) for m in _BLOCK.finditer(text)}


def fill(text: str, contents: Mapping[str, str]) -> str:
    """``text`` with the blocks named in ``contents`` replaced."""
    def sub(m: re.Match) -> str:
        name = m.group(1)
        body = contents.get(name, m.group(2))
        return f"<!-- gen:{name} -->\n{body.strip(chr(10))}\n<!-- /gen:{name} -->"
    return _BLOCK.sub(sub, text)


def write_block(page: Path, name: str, body: str) -> None:
    """Replace the block ``name`` of ``page`` (a benchmark writing its table); the block must exist."""
    text = Path(page).read_text()
    if name not in blocks(text):
        raise ValueError(f"{page}: no block <!-- gen:{name} --> ... <!-- /gen:{name} -->")
    Path(page).write_text(fill(text, {name: body}))


def generate(names: set[str], ds: Any, es: Any) -> dict[str, str]:
    """Run the generators ``names`` on the data (``bench-*`` blocks are skipped: benchmarks write them;
    an unknown name is a ValueError naming the known ones)."""
    names = {n for n in names if not n.startswith("bench-")}
    unknown = names - set(GENERATORS)
    if unknown:
        raise ValueError(f"unknown generated block(s) {sorted(unknown)}; known: {sorted(GENERATORS)}")
    return {n: GENERATORS[n](ds, es).strip("\n") for n in sorted(names)}
