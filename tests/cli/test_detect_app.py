"""The detection app on a small twin: annotations, lane changes and skipped trips written, figure drawn,
scores logged to MLflow."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import ROOT
from tests.helpers import SMALL


@pytest.mark.slow  # simulates the twin and detects: the slow suite
def test_detect_app_writes_annotations_and_scores(tmp_path: Path) -> None:
    env = {**os.environ, "COPACC_MLRUNS": str(tmp_path / "mlruns"), "COLUMNS": "160"}
    small = [*SMALL, *(f"twin.trips.trip{i}.n_events=4" for i in (1, 2, 3))]
    r = subprocess.run([sys.executable, "-m", "copacc.cli.detect", f"cache_dir={tmp_path}/cache",
                        f"hydra.run.dir={tmp_path}/run", f"detect_out={tmp_path}/det", "n_figures=1", *small],
                       cwd=ROOT, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    ann = pd.read_csv(tmp_path / "det" / "annotations.csv")
    assert list(ann.columns[:4]) == ["trip", "event", "t0", "t_end"] and len(ann) >= 10   # 12 overtakes simulated
    assert "vs ground truth: precision" in r.stdout + r.stderr
    # every lane change found, the events' ones marked; no trip skipped
    lc = pd.read_csv(tmp_path / "det" / "lane_changes.csv")
    assert list(lc.columns) == ["trip", "change", "t_start", "t_end", "duration_s", "direction", "shift_m",
                                "used_in_event", "role", "rejected"]
    assert (lc["role"] == "out").sum() == len(ann) and len(lc) >= 2 * (ann["t_end_rule"] == "return").sum()
    assert pd.read_csv(tmp_path / "det" / "detect_skipped.csv").empty
    assert len(list((tmp_path / "run").glob("detections_*.png"))) == 1
    assert (tmp_path / "mlruns" / "mlflow.db").is_file()
