"""The twin Hydra app end to end, as a user runs it (subprocess), including --multirun and bad input."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.helpers import SMALL


def _app(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "120"}
    flags = [a for a in args if a.startswith("--")]
    overrides = [a for a in args if not a.startswith("--")]
    return subprocess.run([sys.executable, "-m", "copacc.cli.twin", *flags, f"cache_dir={tmp}/cache",
                           f"hydra.run.dir={tmp}/run", f"hydra.sweep.dir={tmp}/multi", *overrides],
                          cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)


@pytest.mark.slow  # simulates the default twin: the slow suite
def test_app_simulates_prints_summary_and_writes_figure(tmp_path: Path) -> None:
    r = _app(tmp_path, *SMALL, "seed=3", "twin.driver.desired_speed_offset_kmh=15")
    assert r.returncode == 0, r.stderr
    assert "events per trip and mode" in r.stdout
    assert "d000_trip3" in r.stdout
    assert (tmp_path / "run" / "example_events.png").stat().st_size > 10_000
    counts = (tmp_path / "run" / "events_by_trip.csv").read_text().splitlines()
    assert counts[-1].split(",")[-1] == "6"
    caches = list((tmp_path / "cache").glob("twin-*"))
    assert len(caches) == 1
    r2 = _app(tmp_path, *SMALL, "seed=3", "twin.driver.desired_speed_offset_kmh=15")
    assert "reused cached data set" in r2.stderr + r2.stdout


@pytest.mark.slow  # simulates the default twin: the slow suite
def test_multirun_over_seeds(tmp_path: Path) -> None:
    r = _app(tmp_path, "--multirun", *SMALL, "seed=0,1")
    assert r.returncode == 0, r.stderr
    assert len(list((tmp_path / "cache").glob("twin-*"))) == 2
    assert (tmp_path / "multi" / "0" / "events_by_trip.csv").is_file()
    assert (tmp_path / "multi" / "1" / "events_by_trip.csv").is_file()


#: impossible twin values and the key the error must name
IMPOSSIBLE = [
    ("twin.acc.time_gap_s=-1", "twin.acc.time_gap_s"),
    ("twin.trips.trip2.n_events=0", "twin.trips.trip2.n_events"),
    ("twin.logger.rates_hz.radar=0", "twin.logger.rates_hz.radar"),
    ("twin.trips.trip1.type=autopilot", "twin.trips.trip1.type"),
]


@pytest.mark.parametrize("override, key", IMPOSSIBLE)
def test_an_impossible_twin_value_is_an_error_naming_its_key(override: str, key: str) -> None:
    """What the app checks before simulating, in-process: the error names the full key."""
    from hydra import compose, initialize_config_dir

    from copacc.data.twin.config import TwinConfigError
    from copacc.run.data import build_twin_config
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="twin", overrides=[override])
    with pytest.raises(TwinConfigError, match=key.replace(".", r"\.")):
        build_twin_config(cfg)


@pytest.mark.parametrize("override, key", IMPOSSIBLE)
@pytest.mark.slow   # the app in a subprocess (its messages: in-process, fast)
def test_impossible_config_stops_before_simulating(tmp_path: Path, override: str, key: str) -> None:
    r = _app(tmp_path, *SMALL, override)
    assert r.returncode == 2
    assert key in r.stderr + r.stdout
    assert not (tmp_path / "cache").exists()


@pytest.mark.slow  # simulates the default twin: the slow suite
def test_app_prints_the_realism_report(tmp_path: Path) -> None:
    import pandas as pd
    import yaml
    r = _app(tmp_path, *SMALL, "report=true")
    assert r.returncode == 0, r.stderr
    assert "ACC following time headway p50" in r.stdout and "twin vs reference driving data" in r.stdout
    tab = pd.read_csv(tmp_path / "run" / "realism.csv")
    refs = yaml.safe_load((ROOT / "conf" / "realism" / "default.yaml").read_text())
    assert list(tab["quantity"]) == [v["label"] for v in refs.values()]
    assert tab["source"].notna().all() and (tmp_path / "run" / "realism.md").read_text().startswith("| quantity")
    r = _app(tmp_path, *SMALL, "report=true", "twin.logger.formats=[mdf4]")
    assert r.returncode == 2 and "twin.logger.formats must hold 'parquet'" in r.stderr + r.stdout
