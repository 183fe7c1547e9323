"""Benchmark: wall time of building an EventSet from twin logs (read, 50 Hz sync, events, features).

    python benchmarks/bench_eventset.py            # the default data set (simulated once, cached)
    python benchmarks/bench_eventset.py --fleet    # also the 100-driver data set (22,300 events)

The data sets are cached under data/cache/ (the fleet one takes ~3 min to simulate the first time);
only the build is timed. Results are appended to benchmarks/results/eventset.csv.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

from _results import append_rows

from copacc.data.build import build_eventset
from copacc.data.twin.config import LoggerConfig, TwinConfig
from copacc.data.twin.dataset import cached_dataset

ROOT = Path(__file__).resolve().parents[1]


def bench(name: str, cfg: TwinConfig, seed: int) -> dict[str, object]:
    ds, _ = cached_dataset(cfg, seed, ROOT / "data" / "cache", n_jobs=2, progress=True)
    t = time.perf_counter()
    es, rep = build_eventset(ds.root / "logs", ds.root / "annotations.csv", trips=ds.root / "trips.csv",
                             progress=True)
    wall = time.perf_counter() - t
    reasons = rep.skipped["reason"].str.split(r" [(\[]", regex=True).str[0].value_counts().to_dict()
    return {"case": name, "trips": len(ds.trips), "events": es.n, "skipped": len(rep.skipped),
            "wall_s": round(wall, 2), "events_per_s": round(es.n / wall, 1),
            "skip_reasons": "; ".join(f"{k}: {v}" for k, v in reasons.items())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fleet", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    logging.basicConfig(level=logging.ERROR)       # the skip list is summarised in the result row
    rows = [bench("default", TwinConfig(), args.seed)]
    if args.fleet:
        fleet = TwinConfig(n_drivers=100, logger=LoggerConfig(formats=["parquet"], write_truth_state=False))
        rows.append(bench("fleet100", fleet, args.seed))
    append_rows("eventset", rows)
    for r in rows:
        print(r)


if __name__ == "__main__":
    main()
