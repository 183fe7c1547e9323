"""Overtake detectors on constructed frames with known answers, on the twin, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from copacc.data.events import read_annotations
from copacc.detect import DetectorError, KinematicDetector, LaneDetector, match_events
from tests.detect.signals import frame


@pytest.mark.parametrize("det, tol", [(LaneDetector(), 0.1), (KinematicDetector(), 0.3)], ids=["lane", "kinematic"])
def test_clean_lane_change_left_and_back_is_one_overtake(det, tol) -> None:
    t, d = frame([(30.0, 50.0)])
    ev = det.detect(t, d, trip="x")
    assert len(ev) == 1
    assert ev["t0"].iloc[0] == pytest.approx(30.0, abs=tol)
    assert ev["t_end"].iloc[0] == pytest.approx(50.0, abs=tol)
    assert ev["direction"].iloc[0] == "left" and ev["confidence"].iloc[0] == 1.0
    assert ev["lane_change_s"].iloc[0] == pytest.approx(5.0, abs=0.5)


@pytest.mark.parametrize("det", [LaneDetector(), KinematicDetector()], ids=["lane", "kinematic"])
def test_lane_change_without_a_vehicle_to_pass_is_not_an_overtake(det) -> None:
    t, d = frame([(30.0, 50.0)], target=False)
    assert det.detect(t, d).empty
    assert len(det.changes_) == 2                   # the two lane changes were seen, and rejected


@pytest.mark.parametrize("det", [LaneDetector(), KinematicDetector()], ids=["lane", "kinematic"])
def test_two_overtakes_close_together_are_two_events(det) -> None:
    t, d = frame([(30.0, 45.0), (58.0, 73.0)])
    ev = det.detect(t, d)
    assert len(ev) == 2
    np.testing.assert_allclose(ev["t0"], [30.0, 58.0], atol=0.3)
    np.testing.assert_allclose(ev["t_end"], [45.0, 73.0], atol=0.3)


def test_lane_channel_dropout_is_bridged_or_reported() -> None:
    # 1 s drop-out across the crossing (t0 + 2.5 s): bridged, event found, confidence 0.7
    t, d = frame([(30.0, 50.0)], dropout=(32.0, 33.0))
    det = LaneDetector(max_dropout_s=2.0)
    ev = det.detect(t, d)
    assert len(ev) == 1 and ev["confidence"].iloc[0] == pytest.approx(0.7)
    assert ev["t0"].iloc[0] == pytest.approx(30.0, abs=0.3)
    # 6 s drop-out over the whole change: not detected from the lane channel, and listed
    t, d = frame([(30.0, 50.0)], dropout=(29.0, 35.0))
    ev = det.detect(t, d)
    assert ev.empty and det.report_ and det.report_[0][0] == pytest.approx(28.98, abs=0.05)
    # ... the kinematic detector, which needs no lane channel, still finds it
    assert len(KinematicDetector().detect(t, d)) == 1


def test_missing_channels_are_named() -> None:
    t, d = frame([(30.0, 50.0)])
    no_lane = {k: v for k, v in d.items() if k not in ("lane_id", "lane_offset")}
    with pytest.raises(DetectorError, match=r"LaneDetector needs channel\(s\) \['lane_id', 'lane_offset'\].*KinematicDetector"):
        LaneDetector().detect(t, no_lane, source="car.mf4")
    with pytest.raises(DetectorError, match=r"car.mf4: KinematicDetector needs channel\(s\) \['yaw_rate'\]"):
        KinematicDetector().detect(t, {k: v for k, v in d.items() if k != "yaw_rate"}, source="car.mf4")


def test_matching_rule() -> None:
    ref = pd.DataFrame({"trip": ["a", "a", "b"], "event": [1, 2, 1], "t0": [10.0, 40.0, 5.0], "t_end": [20.0, 50.0, 9.0]})
    det = pd.DataFrame({"trip": ["a", "a", "a", "b"], "event": [1, 2, 3, 1], "t0": [10.2, 11.0, 70.0, 5.0],
                        "t_end": [20.4, 19.0, 80.0, 9.5]})
    s = match_events(det, ref)
    assert s["n_matched"] == 2 and s["precision"] == 0.5 and s["recall"] == pytest.approx(2 / 3)
    # one-to-one: of the two detections overlapping ("a", 1), the better one (det 1, IoU 0.94) wins
    assert sorted(zip(s["matches"]["trip"], s["matches"]["event"], s["matches"]["det_event"])) == \
        [("a", 1, 1), ("b", 1, 1)]


def test_detectors_on_the_small_twin(small_ds, tmp_path: Path) -> None:
    """Both detectors find the small twin's overtakes one-to-one (the calibrated figures are the default
    twin's, below; measured here: lane 1.000 / 1.000, kinematic 1.000 / 0.975), and their output is an
    annotation file the EventSet build accepts."""
    from copacc.run.detect import detect_folder

    truth = small_ds.events.rename(columns={"t0_s": "t0", "t_end_s": "t_end"})[["trip", "event", "t0", "t_end"]]
    for det, recall in ((LaneDetector(), 0.95), (KinematicDetector(), 0.9)):
        found, _ = detect_folder(small_ds.root / "logs", det, progress=False)
        s = match_events(found, truth)
        assert s["precision"] >= 0.95 and s["recall"] >= recall, (type(det).__name__, s["precision"], s["recall"])
        assert s["t0_mae_s"] < 0.6 and s["t_end_mae_s"] < 1.2
    found.to_csv(tmp_path / "annotations.csv", index=False)
    assert len(read_annotations(tmp_path / "annotations.csv")) == len(found)


@pytest.mark.slow   # calibrated on the default twin
def test_detectors_on_the_default_twin(default_ds, tmp_path: Path) -> None:
    from copacc.run.detect import detect_folder

    truth = default_ds.events.rename(columns={"t0_s": "t0", "t_end_s": "t_end"})[["trip", "event", "t0", "t_end"]]
    lane, _ = detect_folder(default_ds.root / "logs", LaneDetector(), progress=False)
    s = match_events(lane, truth)
    # curved roads and non-overtake lane changes (issue 18): precision is no longer free
    assert s["precision"] >= 0.95 and s["recall"] >= 0.95       # measured 0.996 / 0.996 (0.991 before issue 12)
    assert s["t0_mae_s"] < 0.6 and s["t_end_mae_s"] < 0.6        # measured 0.19 / 0.36 s
    # issue 12: 221 events end at the return (the same as before), 2 at the pass: one whose return is not
    # found, one whose return's fitted duration (15.4 s) is above max_change_s
    assert (lane["t_end_rule"] == "return").sum() >= 215 and (lane["t_end_rule"] == "pass").sum() <= 5
    kin, _ = detect_folder(default_ds.root / "logs", KinematicDetector(), progress=False)
    s = match_events(kin, truth)
    assert s["precision"] >= 0.95 and s["recall"] >= 0.93        # measured 0.995 / 0.969 (1.000 / 0.901 before
    assert s["t0_mae_s"] < 0.6 and s["t_end_mae_s"] < 1.2        # issue 12); 0.28 / 0.63 s (0.27 / 0.33 s)
    # 206 return events and 11 pass events: the no-return rule alone leaves every return event as it was;
    # the fitted-duration range changes 7 return pairings (1 lost: an 18.7 s fitted change out; 6 found, 1 false)
    assert set(kin["t_end_rule"]) == {"return", "pass"}
    # detector output is an annotation file the EventSet build accepts
    lane.to_csv(tmp_path / "annotations.csv", index=False)
    ann = read_annotations(tmp_path / "annotations.csv")
    assert len(ann) == len(lane)


def _curve(t: np.ndarray, start: float, radius: float = 800.0, ramp_s: float = 6.0, arc_s: float = 20.0) -> np.ndarray:
    """Curvature (1/m) of a clothoid-arc-clothoid curve entered at ``start`` (time domain, constant speed)."""
    up = np.clip((t - start) / ramp_s, 0, 1)
    down = np.clip((t - start - ramp_s - arc_s) / ramp_s, 0, 1)
    return (up - down) / radius


def test_curves_are_not_lane_changes_for_the_kinematic_detector() -> None:
    # a straight drive through three curves (left, right, left), no lane change: the road's yaw rate only
    t, d = frame([], duration=300.0)
    kappa = _curve(t, 40.0) - _curve(t, 120.0, radius=600.0) + _curve(t, 200.0, radius=1200.0, arc_s=8.0)
    d["yaw_rate"] = d["yaw_rate"] + d["speed"] * kappa
    det = KinematicDetector(use_map_curvature=False)
    assert det.detect(t, d).empty and len(det.changes_) == 0
    # the settings before issue 18 (120 s moving-average heading high-pass, no curvature removal) see
    # lane changes in the curves, with fitted durations of 18-19 s: now rejected (above max_change_s)
    old = KinematicDetector(max_change_s=10.0, highpass_s=120.0, heading_filter="mean", curvature_window_s=0.0,
                            use_map_curvature=False)
    assert old.detect(t, d).empty and len(old.changes_) == 0
    lc = old.lane_changes_
    assert len(lc) >= 2 and (lc["duration_s"] > 17.0).all()                # measured 17.99 ... 19.00 s
    assert lc["rejected"].str.contains("> max_change_s = 10 s").all()


@pytest.mark.parametrize("with_map", [False, True], ids=["median", "map"])
def test_overtake_inside_a_curve_is_found_with_its_t0(with_map: bool) -> None:
    t, d = frame([(100.0, 120.0)], duration=300.0)
    kappa = _curve(t, 80.0, radius=700.0, arc_s=40.0)
    d["yaw_rate"] = d["yaw_rate"] + d["speed"] * kappa
    if with_map:
        d["road_curvature"] = np.where((t > 60) & (t < 160), kappa, np.nan)   # map data for part of the road
    ev = KinematicDetector(use_map_curvature=with_map).detect(t, d)
    assert len(ev) == 1
    assert ev["t0"].iloc[0] == pytest.approx(100.0, abs=0.5)
    assert ev["t_end"].iloc[0] == pytest.approx(120.0, abs=0.5)


@pytest.mark.parametrize("det", [LaneDetector(), KinematicDetector()], ids=["lane", "kinematic"])
def test_lane_change_that_passes_nobody_is_not_an_overtake(det) -> None:
    # left and back with a vehicle 90 m ahead in the right lane that is not slower (0.5 m/s faster)
    t, d = frame([(30.0, 50.0)])
    tv = (t > 15) & (t < 30 + 2.5) | (t > 50 + 2.5)
    d["target_valid"] = tv.astype(float)
    d["target_distance"] = np.where(tv, 90.0 + 0.5 * (t - 15.0), np.nan)
    d["target_rel_speed"] = np.where(tv, 0.5, np.nan)
    assert det.detect(t, d).empty and len(det.changes_) == 2
    # the same lane changes around a vehicle 40 m ahead that is 4 m/s slower: an overtake
    d["target_distance"] = np.where(tv, 40.0 - 4.0 * (t - 30.0).clip(-15, None), np.nan)
    d["target_rel_speed"] = np.where(tv, -4.0, np.nan)
    assert len(det.detect(t, d)) == 1
    # without the check (min_gain_frac = 0) the first case is taken for an overtake
    d["target_distance"] = np.where(tv, 90.0 + 0.5 * (t - 15.0), np.nan)
    d["target_rel_speed"] = np.where(tv, 0.5, np.nan)
    assert len(type(det)(min_gain_frac=0.0).detect(t, d)) == 1


def test_lane_crossing_spike_is_removed() -> None:
    # lane id switches one sample before the offset does: a one-sample spike of a lane width
    t, d = frame([(30.0, 50.0)])
    k = int(np.argmax(d["lane_id"] > 0.5))
    d["lane_id"][k - 1] = 1.0
    y, _ = LaneDetector().lateral_position(t, d)
    assert np.abs(np.diff(y)).max() < 0.2
