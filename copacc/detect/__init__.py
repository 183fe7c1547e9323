"""Automatic overtake detection: find the active passing phase in synchronised trip frames.

The detectors (:mod:`copacc.detect.detectors`) return the overtakes of one trip in the annotation
format and keep every lane change they found in ``lane_changes_``; :func:`match_events` scores
detections against reference events.
"""

from copacc.detect.detectors import EVENT_COLUMNS, LANE_CHANGE_COLUMNS, DetectorError, KinematicDetector, LaneDetector
from copacc.detect.evaluate import match_events

__all__ = ["DetectorError", "LaneDetector", "KinematicDetector", "match_events", "EVENT_COLUMNS", "LANE_CHANGE_COLUMNS"]
