"""``dualservo calibrate head``: the whole procedure on a robot backend, with a report."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from dualservo.calibration.collect import (
    OFF_CENTRE_PX,
    board_centre,
    collect_views,
    gaze_configurations,
    still_frame,
)
from dualservo.calibration.head_eye import BoardView, CalibrationResult, calibrate_head_eye
from dualservo.calibration.lenses import calibrate_lenses
from dualservo.errors import DualservoError
from dualservo.model.nominal import NominalModel
from dualservo.objects import CalibrationBoard
from dualservo.robot.backend import RobotBackend


@dataclass(frozen=True, slots=True)
class HeadCalibrationRun:
    result: CalibrationResult
    seconds_simulated: float
    lens_views: int = 0  # views of the board held elsewhere, for the lenses


LENS_OFF_CENTRE_PX = 150.0  # how far off the image centre the board held for the lenses may land [px]


def look_at_board(backend: RobotBackend, nominal: NominalModel, board: CalibrationBoard, views: int,
                  rng: np.random.Generator, off_centre_px: float = OFF_CENTRE_PX) -> list[BoardView]:
    """Find the board from the current gaze and look at it from ``views`` gazes (``gaze_configurations``)."""
    frame, _ = still_frame(backend)
    centre = board_centre(frame, nominal, board)
    if centre is None:
        raise DualservoError("the calibration board is not seen by both eyes from the starting gaze; "
                             "place it in front of the head")
    head = nominal.profile.index(nominal.profile.head.joints)
    return collect_views(backend, board, gaze_configurations(backend, nominal, centre, views, rng, off_centre_px),
                         nominal.lower[head], nominal.upper[head])


def calibrate_head(backend: RobotBackend, nominal: NominalModel, board: CalibrationBoard, views: int,
                   rng: np.random.Generator, lens_backends: Iterable[RobotBackend] = ()) -> HeadCalibrationRun:
    """Head-eye calibration (II-C): the eyes' mountings from ``views`` gazes at the board.

    ``lens_backends``: the same robot with the board held elsewhere (nearer, farther, turned). Their views and
    these calibrate the lenses first (intrinsics, distortion), and the head joints' encoder offsets are then
    fitted with the mountings; a place where the eyes do not both find the board is left out. Without them the
    lenses stay the profile's pinholes (one board pose cannot tell the focal length from the distance well
    enough) and the head's encoders are trusted, as before."""
    start = backend.read().time
    seen = look_at_board(backend, nominal, board, views, rng)
    held: list[BoardView] = []
    for other in lens_backends:
        try:
            held += look_at_board(other, nominal, board, views // 2, rng, LENS_OFF_CENTRE_PX)
        except DualservoError:  # held where the eyes do not both find it: the other places may do
            continue
    if held:
        lenses = calibrate_lenses(seen + held, nominal, board)
        result = calibrate_head_eye(seen, nominal, board, fit_head_offsets=True, lenses=lenses)
    else:
        result = calibrate_head_eye(seen, nominal, board)
    return HeadCalibrationRun(result, backend.read().time - start, len(held))
