"""Benchmark: single-context latency and batch throughput, the Python model against its ONNX export.

    python benchmarks/bench_serve.py                 # every zoo model, default twin (seed 0)
    python benchmarks/bench_serve.py --calls 1000    # more calls per latency estimate

Each model is fitted on the training part of the paper's 80/20 split of the default twin's EventSet
(107 events), then measured side by side in this one process, on one thread (torch, BLAS/OpenMP and
ONNX Runtime each limited to one):

* **naive**: ``model.predict(x[None, :])``, the scikit-learn-style call on one context;
* **onnx**: :meth:`copacc.export.runtime.OnnxProfilePredictor.predict_one` on the exported graph.

Latency: ``--calls`` naive / ``--onnx-calls`` exported calls after ``--warmup`` warm-up calls (the
exported path first, then the naive call), the contexts cycling over all events;
p50 / p99 of the wall time per call. Batch: one call on ``--batch`` contexts (the events tiled), time
per event. The exported path's calls are also cut into 5 consecutive blocks, whose smallest and largest
p50 show how much the latency drifts within the run. The largest |onnx - naive| over all events is
printed beside. For the hybrid, the graph
is also cut into its stages (an empty graph: the per-call overhead; the classifier; the decoder)
to show what dominates. Appends to ``benchmarks/results/serve.csv`` and writes the docs/export.md block
``gen:bench-serve``.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np
from _results import append_rows, markdown

ROOT = Path(__file__).resolve().parents[1]

MODELS = ("hybrid", "gpr", "gmr", "mlp", "ridge", "mean", "knn")


def _latency(fn, xs: np.ndarray, calls: int, warmup: int, blocks: int = 1) -> tuple[float, float, float, float]:
    """p50, p99 in seconds of ``fn(x)`` over ``calls`` contexts cycling through ``xs`` (F,) rows, and the
    smallest and largest p50 of ``blocks`` equal consecutive blocks of those calls (how much it drifts)."""
    for i in range(warmup):
        fn(xs[i % len(xs)])
    ts = np.empty(calls)
    for i in range(calls):
        x = xs[i % len(xs)]
        t = time.perf_counter()
        fn(x)
        ts[i] = time.perf_counter() - t
    block_p50 = [float(np.percentile(b, 50)) for b in np.array_split(ts, blocks)]
    return float(np.percentile(ts, 50)), float(np.percentile(ts, 99)), min(block_p50), max(block_p50)


def _batch(fn, X: np.ndarray) -> float:
    """Seconds per event of one ``fn(X)`` call (best of 3)."""
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        fn(X)
        best = min(best, time.perf_counter() - t)
    return best / len(X)


def _stages(model, xs: np.ndarray, calls: int, warmup: int) -> list[dict[str, object]]:
    """The hybrid's graph cut into stages: p50 single-context latency of each as its own graph."""
    import onnx

    from copacc.export import onnx_export as E
    from copacc.export.graph import Graph
    from copacc.export.runtime import OnnxProfilePredictor, session

    def graph(build) -> float:
        g = Graph()
        x = g.input(E.INPUT, np.float64, model.n_features_in_)
        m = g.model([build(g, x)], [E.OUTPUT])
        width = int(session(m).run(None, {E.INPUT: xs[:1]})[0].shape[1])
        onnx.helper.set_model_props(m, {"copacc.n_features": str(model.n_features_in_), "copacc.L": str(width)})
        return _latency(OnnxProfilePredictor(m).predict_one, xs, calls, warmup)[0]     # as the fast path calls it

    def label_as_profile(g, x):
        lab = E._classifier_label(g, x, model.classifier_, model.n_features_in_, model.k_)
        return g.node("Cast", [g.node("Unsqueeze", [lab, g.const([1])])], to=11)

    def decoder_only(g, x):
        lab = g.node("Cast", [g.node("ReduceSum", [g.node("Mul", [x, g.const(0.0)]), g.const([1])], keepdims=0)], to=7)
        return E._decoder_residual(g, x, lab, model.decoder_, model.k_)

    rows = [("per-call overhead (an empty graph)", lambda g, x: g.node("Identity", [x])),
            (f"classifier ({type(model.classifier_).__name__})", label_as_profile),
            (f"decoder ({type(model.decoder_).__name__})", decoder_only),
            ("the whole hybrid graph", lambda g, x: E._hybrid(g, x, model))]
    return [{"stage": name, "p50_us": round(graph(b) * 1e6, 1)} for name, b in rows]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=300, help="single-context calls of the naive predict")
    ap.add_argument("--onnx-calls", type=int, default=3000, help="single-context calls of the exported path")
    ap.add_argument("--warmup", type=int, default=50)
    ap.add_argument("--batch", type=int, default=10_000)
    ap.add_argument("--models", nargs="+", default=list(MODELS))
    ap.add_argument("--no-readme", action="store_true", help="do not rewrite the docs/export.md block")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    import torch
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate
    from threadpoolctl import threadpool_limits

    from copacc.evaluate.splits import paper_split
    from copacc.export.onnx_export import NotExportable, to_onnx
    from copacc.export.runtime import OnnxProfilePredictor
    from copacc.paths import CONF_DIR
    from copacc.run.data import get_eventset

    torch.set_num_threads(1)
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("train", overrides=["progress=false"])
        es, _, _ = get_eventset(cfg, quiet=True)
        keep = np.isin(es.mode, list(cfg.protocol.train_modes))
        X, A, strata = es.contexts[keep], es.profiles[keep], es.mode[keep]
        tr = paper_split(strata, float(cfg.protocol.test_size), int(cfg.seed))[0].train
        xs = es.contexts                                          # every event, cycled
        Xb = np.tile(es.contexts, (int(np.ceil(args.batch / es.n)), 1))[: args.batch]
        rows, stages, verdict = [], [], ""
        for name in args.models:
            mcfg = cfg.model if name == "hybrid" else compose("train", overrides=[f"model={name}"]).model
            with threadpool_limits(limits=1):
                model = instantiate(mcfg).fit(X[tr], A[tr])
                try:
                    fast = OnnxProfilePredictor(to_onnx(model))
                except NotExportable as e:
                    fast, why = None, str(e).split(" (")[0]
                if fast is not None:       # the exported path first, then the naive call: one after the other
                    onnx = _latency(fast.predict_one, xs, args.onnx_calls, args.warmup, blocks=5)
                    onnx_batch = _batch(fast.predict, Xb)
                naive = _latency(lambda x, m=model: m.predict(x[None, :]), xs, args.calls, args.warmup)
                naive_batch = _batch(model.predict, Xb)
            row = {"model": name, "train events": len(tr), "naive p50": f"{naive[0] * 1e3:.3g} ms",
                   "naive p99": f"{naive[1] * 1e3:.3g} ms", "naive batch / event": f"{naive_batch * 1e6:.3g} µs"}
            if fast is None:
                rows.append({**row, "onnx p50": "not exported", "onnx p50, 5 blocks": "", "onnx p99": "", "speed-up p50": "",
                             "onnx batch / event": "", "max abs diff (m/s²)": why})
                continue
            diff = float(np.abs(fast.predict(es.contexts) - model.predict(es.contexts)).max())
            rows.append({**row, "onnx p50": f"{onnx[0] * 1e6:.3g} µs",
                         "onnx p50, 5 blocks": f"{onnx[2] * 1e6:.3g}–{onnx[3] * 1e6:.3g} µs", "onnx p99": f"{onnx[1] * 1e6:.3g} µs",
                         "speed-up p50": f"{naive[0] / onnx[0]:.0f}×", "onnx batch / event": f"{onnx_batch * 1e6:.3g} µs",
                         "max abs diff (m/s²)": f"{diff:.2g}"})
            if name == "hybrid":
                with threadpool_limits(limits=1):
                    stages = _stages(model, xs, args.onnx_calls, args.warmup)
                verdict = (f"Issue 17's target for the hybrid, p50 ≤ 100 µs and ≥ 20× the naive call: p50 "
                           f"{onnx[0] * 1e6:.0f} µs ({'met' if onnx[0] <= 100e-6 else 'not met'}), "
                           f"{naive[0] / onnx[0]:.0f}× ({'met' if naive[0] / onnx[0] >= 20 else 'not met'}).")
            print(rows[-1], flush=True)
    stamp = time.strftime("%Y-%m-%d")
    append_rows("serve", [{"date": stamp, **r} for r in rows])
    table = markdown(rows)
    print(table)
    body = (f"Measured by `python benchmarks/bench_serve.py` ({stamp}, this 2-core machine, one thread; "
            f"single-context latency over {args.calls} naive / {args.onnx_calls} exported calls after {args.warmup} "
            f"warm-up calls, contexts cycling over all events; batch of {args.batch}; "
            f"models fitted on the paper split's {len(tr)} training events of the default twin):\n\n" + table)
    if stages:
        st = markdown(stages)
        print(st)
        print(verdict)
        body += ("\n\n" + verdict + "\n\nWhere the exported hybrid's time goes (each stage as its own graph, "
                 "measured after the naive calls, p50):\n\n" + st)
    if not args.no_readme:
        from copacc.report.blocks import write_block
        write_block(ROOT / "docs" / "export.md", "bench-serve", body)


if __name__ == "__main__":
    main()
