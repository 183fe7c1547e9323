"""What the determinism contract covers, computed once: ``python -m tests.contract_snapshot <out folder>``.

Simulates a small twin (seed 0), builds its EventSet, runs the paper protocol with a hybrid (ridge
decoder), the MLP and the hybrid with the paper's CNN decoder, and writes ``snapshot.json``: the
discrete results (events, modes, skipped, K, cluster and predicted labels), the data floats (contexts,
profiles, the truth of the events), the metrics, and a digest of every file of the data set. ``tests/test_reproducibility.py`` runs it twice, once as this CPU computes
and once as an older one would (:func:`copacc.reproducibility.baseline_environment`), and compares.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

#: the snapshot's twin: three short trips
TRIPS = {"trip1": ("forced_acc", 8), "trip2": ("manual", 24), "trip3": ("shared", 20)}


def _protocol(es, ds, model) -> dict:
    from copacc.evaluate.protocol import ProtocolConfig, run_protocol
    from copacc.run.data import truth_intents
    res = run_protocol(es, model, ProtocolConfig(), seed=0, truth_intent=truth_intents(ds, es))
    out = {"metrics": {k: float(v) for k, v in sorted(res.metrics.items()) if k.startswith(("test/", "hybrid/"))},
           "test_events": [[str(t), int(e)] for t, e in zip(res.test.trip, res.test.event)]}
    if "cluster_true" in res.predictions:
        out["labels_test_true"] = res.predictions["cluster_true"].astype(int).tolist()
        out["labels_test_predicted"] = res.predictions["cluster_pred"].astype(int).tolist()
        out["labels_train"] = np.asarray(res.train_labels).astype(int).tolist()
    return out


def snapshot(out: Path) -> dict:
    """Simulate, build and fit; the record of :mod:`copacc.reproducibility`'s contract."""
    from sklearn.ensemble import RandomForestClassifier

    from copacc.data.build import build_eventset
    from copacc.data.twin.config import TripConfig, TwinConfig
    from copacc.data.twin.dataset import simulate_dataset
    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.cnn_decoder import Cnn1dDecoder
    from copacc.zoo.decoders import RidgeDecoder
    from copacc.zoo.k_selection import SilhouetteStability
    from copacc.zoo.mlp_profile import MlpProfile
    from copacc.zoo.pipeline import HybridProfilePredictor
    cfg = TwinConfig(trips={k: TripConfig(t, n) for k, (t, n) in TRIPS.items()})
    ds = simulate_dataset(cfg, 0, out / "twin", progress=False)
    r = ds.root
    es, report = build_eventset(r / "logs", r / "annotations.csv", trips=r / "trips.csv", progress=False)
    hybrid = HybridProfilePredictor(AgglomerativeClusterer(), SilhouetteStability(k_min=2, k_max=5),
                                    RandomForestClassifier(n_estimators=60, random_state=0), RidgeDecoder())
    ev = ds.events
    return {
        "events": [[str(a), int(b), float(c), float(d), str(m)] for a, b, c, d, m in
                   zip(es.trip, es.event, es.t0, es.t_end, es.mode)],
        "skipped": report.skipped.astype(str).values.tolist(),
        "truth": {"intent": ev["intent"].astype(str).tolist(), "mode": ev["mode"].astype(str).tolist(),
                  "t0_s": ev["t0_s"].astype(float).tolist(), "t_end_s": ev["t_end_s"].astype(float).tolist(),
                  "peak_accel_mps2": ev["peak_accel_mps2"].astype(float).tolist()},
        "contexts": es.contexts.tolist(), "profiles": es.profiles.tolist(),
        "files": {f: hashlib.sha256((r / f).read_bytes()).hexdigest() for f in sorted(ds.manifest["files"])},
        "hybrid": _protocol(es, ds, hybrid),
        "mlp": _protocol(es, ds, MlpProfile(max_epochs=60, random_state=0)),
        "cnn": _protocol(es, ds, HybridProfilePredictor(
            AgglomerativeClusterer(), SilhouetteStability(k_min=2, k_max=5),
            RandomForestClassifier(n_estimators=60, random_state=0), Cnn1dDecoder(max_epochs=30, random_state=0))),
    }


if __name__ == "__main__":
    target = Path(sys.argv[1])
    target.mkdir(parents=True, exist_ok=True)
    (target / "snapshot.json").write_text(json.dumps(snapshot(target), allow_nan=True))
