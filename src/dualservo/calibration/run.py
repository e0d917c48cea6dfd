"""``dualservo calibrate head``: the whole procedure on a robot backend, with a report."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.calibration.collect import board_centre, collect_views, gaze_configurations, still_frame
from dualservo.calibration.head_eye import CalibrationResult, calibrate_head_eye
from dualservo.errors import DualservoError
from dualservo.model.nominal import NominalModel
from dualservo.objects import CalibrationBoard
from dualservo.robot.backend import RobotBackend


@dataclass(frozen=True, slots=True)
class HeadCalibrationRun:
    result: CalibrationResult
    seconds_simulated: float


def calibrate_head(backend: RobotBackend, nominal: NominalModel, board: CalibrationBoard, views: int,
                   rng: np.random.Generator) -> HeadCalibrationRun:
    """Find the board from the current gaze, look at it from ``views`` gazes, and fit (II-C)."""
    start = backend.read().time
    frame, _ = still_frame(backend)
    centre = board_centre(frame, nominal, board)
    if centre is None:
        raise DualservoError("the calibration board is not seen by both eyes from the starting gaze; "
                             "place it in front of the head")
    head = nominal.profile.index(nominal.profile.head.joints)
    seen = collect_views(backend, board, gaze_configurations(backend, nominal, centre, views, rng),
                         nominal.lower[head], nominal.upper[head])
    result = calibrate_head_eye(seen, nominal, board)
    return HeadCalibrationRun(result, backend.read().time - start)
