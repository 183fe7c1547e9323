"""Shared test inputs: small twin configurations, synthetic profile families, a car-style log.

Test modules import these from here (never from one another).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType

import numpy as np
import pandas as pd

# --- twin configurations for app tests (Hydra overrides) -----------------------------------------
#: the smallest twin: 2 events per trip (conf/debug/tiny.yaml, what a user types for a smoke run)
SMALL = ["debug=tiny"]

#: a small twin that every model fits: 10 + 60 + 50 events (conf/debug/small.yaml), the CNN shortened
MID = ["debug=small", "model.decoder.max_epochs=60"]

#: MID without its model override, for sweeps over any model
DATA = [o for o in MID if not o.startswith("model.")]      # the small twin, for any model


# --- synthetic profile families (clustering, K selection) ----------------------------------------
L = 50
TAU = np.linspace(0, 1, L)
CONF = Path(__file__).resolve().parents[2] / "conf" / "model"

# (amplitude m/s², peak time): mean profile values 1.23 > 0.40 > 0.24, so family k is ordered label k
FAMILIES = [(2.0, 0.25), (1.0, 0.15), (0.3, 0.5)]


def families(n: int = 20, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Three bump families of different heights, peak times and widths, with noise; (A (3n, L), family)."""
    rng = np.random.default_rng(seed)
    A, y = [], []
    for k, (amp, tp) in enumerate(FAMILIES):
        a = amp * rng.uniform(0.9, 1.1, (n, 1))
        t = tp + 0.02 * rng.standard_normal((n, 1))
        A.append(a * (TAU / t) * np.exp(1 - TAU / t) + 0.05 * rng.standard_normal((n, L)))
        y.append(np.full(n, k))
    return np.vstack(A), np.concatenate(y)


# --- a car-style log with its own channel names and units (EventSet build) -----------------------
UNITS = {"speed": "km/h", "target_distance": "m", "target_rel_speed": "km/h", "acc_state": "-",
         "acc_set_speed": "km/h", "speed_limit": "km/h", "steering_angle": "deg", "accel_long": "g",
         "accel_lat": "m/s^2", "throttle": "%"}


def write_car_log(path: Path, duration: float = 60.0, rate: float = 20.0, gap: tuple[float, float] | None = None,
               shuffle: bool = False) -> None:
    t = np.arange(0, duration, 1 / rate)
    v_kmh = 100 + 10 * np.sin(t / 10)
    df = pd.DataFrame({"t": t, "CAN_speed": v_kmh, "CAN_target_distance": 60 + 0 * t,
                       "CAN_target_rel_speed": -5 + 0 * t, "CAN_acc_state": np.where(t > 30, 3, 2),
                       "CAN_acc_set_speed": 120 + 0 * t, "CAN_speed_limit": 130 + 0 * t,
                       "CAN_steering_angle": np.sin(t), "CAN_accel_long": np.cos(t / 10) / 9.80665 / 3.6,
                       "CAN_accel_lat": 0 * t, "CAN_throttle": np.where((t > 40) & (t < 45), 30.0, 0.0)})
    if gap is not None:
        df = df[(df["t"] < gap[0]) | (df["t"] > gap[1])]
    if shuffle:
        df = pd.concat([df.iloc[:100], df.iloc[[50]], df.iloc[100:]])     # a duplicated, out-of-order row
    df.to_csv(path, index=False)


def write_annotations(path: Path, rows: list[tuple[str, int, float, float]]) -> Path:
    pd.DataFrame(rows, columns=["trip", "event", "t0", "t_end"]).to_csv(path, index=False)
    return path


# --- benchmark scripts --------------------------------------------------------------------------
BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@contextmanager
def benchmark_module(name: str) -> Iterator[ModuleType]:
    """The script ``benchmarks/<name>.py`` as a module (it imports its sibling ``_results``, so
    benchmarks/ is on the path while the block runs)."""
    sys.path.insert(0, str(BENCH))
    try:
        yield importlib.import_module(name)
    finally:
        sys.path.remove(str(BENCH))
