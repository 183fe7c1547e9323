"""Benchmark: overtake detection on the twin's logs (curved roads, non-overtake lane changes), over seeds.

    python benchmarks/bench_detect.py            # seeds 0-2 x {default, 3x sensor noise, 2 % drops, no map}
                                                 # x {LaneDetector, KinematicDetector (no lane channel),
                                                 #    KinematicDetector as before issue 18}
    python benchmarks/bench_detect.py --fleet    # also the detection time on the 100-driver data set

Scores against the twin's ground-truth passing phases (IoU >= 0.3 matching, copacc.detect.evaluate);
``false_on_courtesy`` counts the false detections that overlap a courtesy lane change of the truth
(a lane change left and back that passes nobody). "before issue 18" is the kinematic detector with the
settings it shipped with: a 120 s moving-average heading high-pass, no road-curvature removal, no
check that the ego passes the vehicle ahead, lane changes of at most 10 s.
Appends to benchmarks/results/detect.csv and prints the rows and a Markdown summary (mean over seeds).
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

import pandas as pd
from _results import append_rows, markdown

from copacc.data.twin.config import LoggerConfig, TwinConfig
from copacc.data.twin.dataset import cached_dataset
from copacc.detect import KinematicDetector, LaneDetector, match_events
from copacc.run.detect import detect_folder

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("precision", "recall", "f1", "t0_mae_s", "t_end_mae_s", "t0_bias_s", "t_end_bias_s")


def scenarios() -> dict[str, TwinConfig]:
    base = LoggerConfig(formats=["parquet"], write_truth_state=False)
    noisy = dataclasses.replace(base, noise={k: 3 * v for k, v in base.noise.items()})
    drops = dataclasses.replace(base, drop_prob=0.02)
    cfg = TwinConfig(logger=base)
    return {"default": cfg, "noise_x3": TwinConfig(logger=noisy), "drop_2pct": TwinConfig(logger=drops),
            "no_map": dataclasses.replace(cfg, road=dataclasses.replace(cfg.road, map_coverage=0.0))}


def detectors() -> dict[str, object]:
    return {"lane": LaneDetector(), "kinematic": KinematicDetector(),
            "kinematic (before issue 18)": KinematicDetector(max_change_s=10.0, min_gain_frac=0.0, highpass_s=120.0,
                                                             heading_filter="mean", curvature_window_s=0.0,
                                                             use_map_curvature=False)}


def _false_on_courtesy(found: pd.DataFrame, matches: pd.DataFrame, man: pd.DataFrame) -> int:
    hit = set(zip(matches["trip"], matches["det_event"]))
    false = found[[(tr, ev) not in hit for tr, ev in zip(found["trip"], found["event"])]]
    cour = man[man["kind"] == "courtesy"]
    n = 0
    for _, f in false.iterrows():
        c = cour[cour["trip"] == f["trip"]]
        n += bool(((c["t_start_s"] < f["t_end"] + 2.0) & (c["t_end_s"] > f["t0"] - 2.0)).any())
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--fleet", action="store_true")
    ap.add_argument("--cache", type=Path, default=ROOT / "data" / "cache")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    rows = []
    for name, cfg in scenarios().items():
        for seed in args.seeds:
            ds, _ = cached_dataset(cfg, seed, args.cache, n_jobs=2, progress=False)
            truth = ds.events.rename(columns={"t0_s": "t0", "t_end_s": "t_end"})[["trip", "event", "t0", "t_end"]]
            man = pd.read_parquet(ds.root / "truth" / "manoeuvres.parquet")
            for dname, det in detectors().items():
                t = time.perf_counter()
                found, _ = detect_folder(ds.root / "logs", det, progress=False)
                wall = time.perf_counter() - t
                s = match_events(found, truth)
                rows.append({"data": name, "seed": seed, "detector": dname,
                             **{k: round(float(s[k]), 4) for k in KEYS},
                             "n_detected": int(s["n_detected"]), "n_true": int(s["n_reference"]),
                             "false_on_courtesy": _false_on_courtesy(found, s["matches"], man),
                             "courtesy_changes": int((man["kind"] == "courtesy").sum()),
                             "wall_s": round(wall, 2)})
                print(rows[-1], flush=True)
    if args.fleet:
        fleet = TwinConfig(n_drivers=100, logger=LoggerConfig(formats=["parquet"], write_truth_state=False))
        ds, _ = cached_dataset(fleet, 0, args.cache, n_jobs=2, progress=True)
        truth = ds.events.rename(columns={"t0_s": "t0", "t_end_s": "t_end"})[["trip", "event", "t0", "t_end"]]
        t = time.perf_counter()
        found, _ = detect_folder(ds.root / "logs", LaneDetector(), progress=True)
        wall = time.perf_counter() - t
        s = match_events(found, truth)
        rows.append({"data": "fleet100", "seed": 0, "detector": "lane", **{k: round(float(s[k]), 4) for k in KEYS},
                     "n_detected": int(s["n_detected"]), "n_true": int(s["n_reference"]), "false_on_courtesy": -1,
                     "courtesy_changes": -1, "wall_s": round(wall, 1)})
        print(rows[-1])
    append_rows("detect", rows)
    df = pd.DataFrame([r for r in rows if r["data"] != "fleet100"])
    summary = []
    for (data, det), g in df.groupby(["data", "detector"], sort=False):
        summary.append({"data": data, "detector": det, "seeds": " / ".join(map(str, g["seed"])),
                        **{k: " / ".join(f"{v:.3f}" if k in ("precision", "recall", "f1") else f"{v:.2f}"
                                         for v in g[k]) for k in ("precision", "recall", "f1", "t0_mae_s",
                                                                  "t_end_mae_s")},
                        "false detections on courtesy changes": " / ".join(map(str, g["false_on_courtesy"]))})
    print()
    print(markdown(summary))


if __name__ == "__main__":
    main()
