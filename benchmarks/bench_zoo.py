"""Benchmark: fit + predict time of every zoo member on the default data set.

    python benchmarks/bench_zoo.py                 # all registered components
    python benchmarks/bench_zoo.py --only decoder  # one slot

Every component is built from its config file (``conf/model/...``, the shipped defaults, seed 0)
and timed on the protocol's training part of the default twin data set (manual + override events,
80 % stratified split: 107 events; predictions on the 27 test events):

* clusterers: ``fit`` at K = 3 on the training profiles + ``predict`` of the test profiles;
* K selectors: ``select`` on the training profiles (with the Ward clusterer, or the selector's own);
* classifiers: ``fit`` on the training contexts (or windows) with Ward K = 3 labels + ``predict``;
* decoders: ``fit`` on contexts, Ward K = 3 labels and residuals + ``predict``;
* ProfilePredictors: ``fit`` + ``predict`` of the whole model (the hybrid with K selection).

Wall time of one run, one process, after a warm-up (imports, tslearn's JIT compilation and
torch's first call are not counted); and, for the stage components, the whole hybrid with that
component swapped in (``hybrid_s``; ``-`` for the predictor rows). Appends to
``benchmarks/results/zoo_speed.csv``, prints a markdown table and writes it into ``docs/zoo.md``.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np
from _results import append_rows
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from sklearn.base import clone
from sklearn.model_selection import StratifiedShuffleSplit

ROOT = Path(__file__).resolve().parents[1]
LIMIT_S = 60.0


def _data():
    from copacc.run.data import get_eventset
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["progress=false"])
    es, _, _ = get_eventset(cfg, quiet=True)
    es = es.subset(np.isin(es.mode, ["manual", "override"]))
    tr, te = next(StratifiedShuffleSplit(1, test_size=0.2, random_state=0).split(es.contexts, es.mode))
    return es.subset(tr), es.subset(te)


def _model(c) -> object:
    ov = [f"model={c.name}"] if c.slot == "predictor" else ["model=hybrid", f"model/{c.slot}={c.name}"]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=ov + ["seed=0"])
    return instantiate(cfg.model)


def _time_component(c, model, tr, te) -> float:
    from copacc.zoo.base import input_kind
    from copacc.zoo.clustering import AgglomerativeClusterer
    ward = AgglomerativeClusterer(n_clusters=3).fit(tr.profiles)
    y = ward.labels_
    t = time.perf_counter()
    if c.slot == "clusterer":
        est = clone(model.clusterer).set_params(n_clusters=3).fit(tr.profiles)
        est.predict(te.profiles)
    elif c.slot == "k_selection":
        clone(model.k_selection).select(tr.profiles)
    elif c.slot == "classifier":
        win = input_kind(model.classifier) == "windows"
        est = clone(model.classifier).fit(tr.windows if win else tr.contexts, y)
        est.predict(te.windows if win else te.contexts)
    elif c.slot == "decoder":
        R = tr.profiles - ward.centroids_[y]
        est = clone(model.decoder).fit(tr.contexts, R, labels=y)
        est.predict(te.contexts, labels=ward.predict(te.profiles))
    return time.perf_counter() - t


def _time_model(model, tr, te) -> float:
    from copacc.zoo.base import needs_windows
    kw_tr = {"windows": tr.windows} if needs_windows(model) else {}
    kw_te = {"windows": te.windows} if needs_windows(model) else {}
    t = time.perf_counter()
    clone(model).fit(tr.contexts, tr.profiles, **kw_tr).predict(te.contexts, **kw_te)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default=None, help="one slot: clusterer, k_selection, classifier, decoder, predictor")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    from copacc.zoo.registry import components
    tr, te = _data()
    rows = []
    for c in components(args.only):
        model = _model(c)
        comp = whole = None
        error = ""
        try:                        # a failing member is a row with its error, the others go on
            comp = _time_component(c, model, tr, te) if c.slot != "predictor" else None   # warm-up
            if c.slot != "predictor":
                comp = _time_component(c, model, tr, te)
            _time_model(model, tr, te) if c.slot == "predictor" else None                   # warm-up
            whole = _time_model(model, tr, te)
        except Exception as err:  # noqa: BLE001
            error = f"{type(err).__name__}: {err}"
        rows.append({"slot": c.slot, "name": c.name, "component_s": None if comp is None else round(comp, 3),
                     "hybrid_or_model_s": None if whole is None else round(whole, 2), "n_train": tr.n,
                     "n_test": te.n, "over_limit": bool(max(whole or 0.0, comp or 0.0) > LIMIT_S), "error": error})
        print(rows[-1], flush=True)
    append_rows("zoo_speed", rows)
    lines = [f"Measured by `python benchmarks/bench_zoo.py` ({tr.n} training / {te.n} test events of the default "
             "twin, one process, after a warm-up):", "",
             "| slot | component | component fit+predict (s) | whole model fit+predict (s) |", "|---|---|---:|---:|"]
    for r in rows:
        comp = "–" if r["component_s"] is None else f"{r['component_s']:.3f}"
        whole = f"failed: {r['error']}" if r["error"] else f"{r['hybrid_or_model_s']:.2f}"
        lines.append(f"| {r['slot']} | {r['name']} | {comp} | {whole} |")
    slow = [r["name"] for r in rows if r["over_limit"]]
    lines.append(f"\nOver {LIMIT_S:.0f} s: {', '.join(slow) or 'none'}.")
    print("\n".join(lines))
    if args.only is None:            # the full table is the one of docs/zoo.md
        from copacc.report.blocks import write_block
        write_block(ROOT / "docs" / "zoo.md", "bench-zoo", "\n".join(lines))


if __name__ == "__main__":
    main()
