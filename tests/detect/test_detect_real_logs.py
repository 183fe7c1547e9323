"""Detection on a real log: the comma2k19 Toyota RAV4 minute (candump + opendbc DBCs), read through the
EventSet build's settings (``build.dbc_paths``). The minute has no lane change (its README says so)."""

from __future__ import annotations

from pathlib import Path

import pytest

from copacc.data.build import BuildConfig
from copacc.data.ingest.channel_map import load_channel_map
from copacc.detect import KinematicDetector
from copacc.run.detect import detect_logs
from tests.detect.conftest import require_path


@pytest.fixture(scope="module")
def comma_minute(shared_data: Path) -> tuple[Path, BuildConfig]:
    log = require_path(shared_data / "comma2k19-example/derived/seg40.candump.log", "comma2k19 candump log")
    dbcs = [require_path(shared_data / "opendbc-toyota" / n, n) for n in
            ("toyota_rav4_2017_pt_generated.dbc", "toyota_adas.dbc")]
    return log.parent, BuildConfig(dbc_paths=[str(p) for p in dbcs])


def test_the_comma2k19_minute_has_no_overtake(comma_minute: tuple[Path, BuildConfig]) -> None:
    folder, build = comma_minute
    res = detect_logs(folder, KinematicDetector(), load_channel_map("toyota_rav4_comma2k19"), build=build,
                      progress=False, keep_frames=1)
    assert res.skipped.empty and res.n_trips == 1
    assert res.annotations.empty and res.lane_changes.empty     # measured: no lane-change candidate at all
    sf = res.frames["seg40.candump"]
    assert sf.t[-1] - sf.t[0] == pytest.approx(60.0, abs=0.5)
    # the heading filter before issue 18 (120 s moving average, no curvature removal) sees a 16.8 s change
    # left at 1.1 s and a 25.0 s one back at 41.4 s — a 40 s "overtake" of the car followed all minute —
    # which the fitted-duration range (max_change_s = 14 s) now rejects
    old = KinematicDetector(highpass_s=120.0, heading_filter="mean", curvature_window_s=0.0)
    assert old.detect(sf.t, sf.data, trip="seg40", source="seg40.candump.log").empty
    lc = old.lane_changes_
    assert list(lc["direction"]) == ["left", "right"]
    assert lc["duration_s"].to_numpy() == pytest.approx([16.8, 25.0], abs=0.5)      # measured 16.79 / 25.03 s
    assert lc["rejected"].str.contains("> max_change_s = 14 s").all()
