"""Where a task's EventSet comes from: your logs (built once per set of inputs, keyed) or a prebuilt folder."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
import yaml
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig

import copacc.data.build as build_mod
from copacc.app_configs import ConfigError
from copacc.run.data import get_eventset
from tests.helpers import UNITS, write_annotations, write_car_log

ROOT = Path(__file__).resolve().parents[2]


def _cfg(**over: object) -> DictConfig:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="train", overrides=[f"{k}={v}" for k, v in over.items()] + ["progress=false"])


def _driver(root: Path, name: str) -> tuple[Path, Path]:
    """<root>/<name>/logs/car1.csv, <root>/<name>/annotations.csv and a channel map; (logs, map)."""
    logs = root / name / "logs"
    logs.mkdir(parents=True)
    write_car_log(logs / "car1.csv")
    write_annotations(root / name / "annotations.csv", [("car1", 1, 20.0, 28.0), ("car1", 2, 38.0, 50.0)])
    cmap = root / "car.yaml"
    if not cmap.is_file():
        cmap.write_text(yaml.safe_dump({"name": "testcar", "time_unit": "s",
                                        "channels": {c: {"source": f"CAN_{c}", "unit": u} for c, u in UNITS.items()}}))
    return logs, cmap


def test_own_logs_are_built_once_per_set_of_inputs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    logs, cmap = _driver(tmp_path, "anna")
    es, ds, out = get_eventset(_cfg(logs=logs, channels=cmap))
    assert ds is None and es.n == 2 and out.parent == logs.parent and out.name.startswith("eventset-logs-")
    real = build_mod.build_eventset
    calls = []
    monkeypatch.setattr(build_mod, "build_eventset", lambda *a, **k: calls.append(1) or real(*a, **k))
    es2, _, out2 = get_eventset(_cfg(logs=logs, channels=cmap))
    assert out2 == out and not calls and es2.fingerprint == es.fingerprint          # reused, not rebuilt
    write_annotations(logs.parent / "annotations.csv", [("car1", 1, 20.0, 28.0)])
    es3, _, out3 = get_eventset(_cfg(logs=logs, channels=cmap))
    assert out3 != out and calls and es3.n == 1                                      # other inputs: other folder
    assert (out / "eventset.json").is_file()                                         # the first is untouched
    # a second driver under the same parent folder name never shares (or overwrites) the folder
    logs_b, _ = _driver(tmp_path, "ben")
    _, _, out_b = get_eventset(_cfg(logs=logs_b, channels=cmap))
    assert out_b.parent == logs_b.parent and out_b != out
    # an explicit eventset_out is reused while the inputs stay the same, rebuilt when they change
    fixed = tmp_path / "fixed"
    n0 = len(calls)
    get_eventset(_cfg(logs=logs, channels=cmap, eventset_out=fixed))
    get_eventset(_cfg(logs=logs, channels=cmap, eventset_out=fixed))
    assert len(calls) == n0 + 1
    get_eventset(_cfg(logs=logs_b, channels=cmap, eventset_out=fixed))
    assert len(calls) == n0 + 2


def test_a_prebuilt_eventset_is_used_as_is(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    logs, cmap = _driver(tmp_path, "anna")
    es, _, out = get_eventset(_cfg(logs=logs, channels=cmap))
    monkeypatch.setattr(build_mod, "build_eventset", lambda *a, **k: pytest.fail("built although eventset= was given"))
    es2, ds, out2 = get_eventset(_cfg(eventset=out))
    assert ds is None and out2 == out and es2.fingerprint == es.fingerprint
    with pytest.raises(ValueError, match="'eventset' and 'logs' both set"):
        get_eventset(_cfg(eventset=out, logs=logs))
    with pytest.raises(ConfigError, match=r"config key 'eventset': folder .*nowhere does not exist"):
        get_eventset(_cfg(eventset=tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError, match="is not an EventSet folder"):
        get_eventset(_cfg(eventset=logs))
    pd.testing.assert_frame_equal(es2.contexts_frame(), es.contexts_frame())
