"""Head-eye calibration (paper II-C): board views from many gazes, then a joint fit."""

from dualservo.calibration.board import detect_board
from dualservo.calibration.collect import collect_views, gaze_configurations, move_head, still_frame
from dualservo.calibration.head_eye import BoardView, CalibrationResult, calibrate_head_eye

__all__ = [
    "BoardView",
    "CalibrationResult",
    "calibrate_head_eye",
    "collect_views",
    "detect_board",
    "gaze_configurations",
    "move_head",
    "still_frame",
]
