"""Automatic overtake detection: find the active passing phase in synchronised trip frames.

The detectors (:mod:`copacc.detect.lane`, :mod:`copacc.detect.kinematic`; their shared rules in :mod:`copacc.detect.base`) return the overtakes of one trip in the annotation
format and keep every lane change they found in ``lane_changes_``; :func:`match_events` scores
detections against reference events.
"""

from copacc.detect.base import EVENT_COLUMNS, LANE_CHANGE_COLUMNS, DetectorError
from copacc.detect.evaluate import match_events
from copacc.detect.kinematic import KinematicDetector
from copacc.detect.lane import LaneDetector

__all__ = ["DetectorError", "LaneDetector", "KinematicDetector", "match_events", "EVENT_COLUMNS", "LANE_CHANGE_COLUMNS"]
