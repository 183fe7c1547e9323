"""The fleet's logger writes only what the EventSet build reads, and the build cannot tell the difference."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hydra import compose, initialize_config_dir

from copacc.data.build import BuildConfig, build_channels, build_eventset
from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import simulate_dataset
from tests.conftest import ROOT


def test_the_fleet_experiment_logs_exactly_the_build_s_channels() -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="fleet", overrides=["experiment=fleet"])
    log = cfg.twin.logger
    assert set(log.channels) == build_channels(BuildConfig()) and list(log.formats) == ["parquet"]
    assert log.write_truth_state is False


def _size(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def test_a_projected_log_gives_the_same_eventset_as_a_full_one(tmp_path: Path) -> None:
    full = TwinConfig(trips={"a": TripConfig("shared", 4), "b": TripConfig("manual", 3)},
                      logger=LoggerConfig(formats=["parquet"], write_truth_state=False))
    fleet = dataclasses.replace(full, logger=dataclasses.replace(full.logger,
                                                                 channels=sorted(build_channels(BuildConfig()))))
    out = {}
    for name, cfg in (("full", full), ("fleet", fleet)):
        ds = simulate_dataset(cfg, 1, tmp_path / name, progress=False)
        r = ds.root
        out[name] = (build_eventset(r / "logs", r / "annotations.csv", trips=r / "trips.csv", progress=False)[0],
                     _size(r / "logs"))
    (es_full, size_full), (es_fleet, size_fleet) = out["full"], out["fleet"]
    assert es_fleet.n == es_full.n == 7 and es_fleet.fingerprint == es_full.fingerprint
    assert size_fleet < 0.8 * size_full
