"""The EventSet Hydra app (the main job of `make run`), on a small twin and on a user's own CSV logs."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.helpers import SMALL


def _app(tmp: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "copacc.cli.eventset", f"cache_dir={tmp}/cache",
                           f"hydra.run.dir={tmp}/run", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={**__import__("os").environ, "COLUMNS": "120"})


@pytest.mark.slow  # simulates and builds the twin twice: the slow suite
def test_main_job_builds_the_eventset_of_the_twin(tmp_path: Path) -> None:
    r = _app(tmp_path, *SMALL)
    assert r.returncode == 0, r.stderr
    assert "EventSet: 6 events" in r.stdout
    assert "kept 6 event(s), skipped 0" in r.stdout + r.stderr
    assert "the 11 context features by mode" in r.stdout
    es_dirs = list((tmp_path / "cache").glob("twin-*/eventset-*"))
    assert len(es_dirs) == 1 and (es_dirs[0] / "eventset.parquet").is_file()
    assert (tmp_path / "run" / "eventset_features_by_mode.csv").is_file()
    again = _app(tmp_path, *SMALL)
    assert "reused cached EventSet" in again.stdout + again.stderr


@pytest.mark.slow   # the app in a subprocess
def test_app_builds_from_user_logs_with_a_channel_map(tmp_path: Path) -> None:
    from tests.helpers import UNITS, write_annotations, write_car_log

    logs = tmp_path / "logs"
    logs.mkdir()
    write_car_log(logs / "car1.csv")
    write_annotations(tmp_path / "annotations.csv", [("car1", 1, 20.0, 28.0), ("car1", 2, 2.0, 4.0)])
    (tmp_path / "trips.csv").write_text("trip,trip_type,driver\ncar1,shared,me\n")
    cmap = tmp_path / "testcar.yaml"
    cmap.write_text("_target_: copacc.data.ingest.channel_map.ChannelMap\nname: testcar\nchannels:\n" +
                    "".join(f"  {c}: {{source: CAN_{c}, unit: '{u}'}}\n" for c, u in UNITS.items()))
    r = _app(tmp_path, f"logs={logs}", f"trips={tmp_path}/trips.csv", f"channels={cmap}", "progress=false")
    assert r.returncode == 0, r.stderr
    assert "kept 1 event(s), skipped 1" in r.stdout + r.stderr
    assert "skipped trip car1 event 2" in r.stdout + r.stderr and "outside the log span" in r.stdout + r.stderr
    out = list(tmp_path.glob("eventset-logs-*"))             # keyed by the inputs: drivers never share it
    assert len(out) == 1 and (out[0] / "eventset.json").is_file()
