"""The eyes' lenses, and which head joints a board can calibrate (paper II-C, beyond it).

A head-eye calibration fixes each eye's intrinsics and distortion first, from
the board held in several places (:func:`calibrate_lenses`), then fits the
mountings and the encoder offsets of :func:`offset_joints` with them held
(``calibration/head_eye.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from dualservo.errors import DualservoError
from dualservo.model.nominal import NominalModel
from dualservo.objects import CalibrationBoard
from dualservo.robot.profile import SIDES, Side

if TYPE_CHECKING:
    from dualservo.calibration.head_eye import BoardView  # which imports this module

Lenses = dict[Side, np.ndarray]  # per side (fx, fy, cx, cy, k1, k2)


def calibrate_lenses(views: list[BoardView], nominal: NominalModel, board: CalibrationBoard) -> Lenses:
    """Each eye's intrinsics and radial distortion (k1; k2 stays 0) from board views (Zhang's method,
    ``cv2.calibrateCamera``). The views need not share a board pose, and should not: a board held at several
    distances and turned against the eye is what tells the focal length from the distance and shows the
    distortion across the image."""
    lenses: Lenses = {}
    for side in SIDES:
        camera = nominal.profile.cameras[side]
        seen = [v.corners[side].astype(np.float32).reshape(-1, 1, 2) for v in views if side in v.corners]
        if len(seen) < 6:
            raise DualservoError(f"lens calibration needs at least 6 views of the board in the {side} eye, "
                                 f"got {len(seen)}")
        # k1 alone: the board's corners reach about two thirds of the way to the image's corners, and a k2 fitted
        # there bends the corners by a pixel or more (with k1 alone the radial error at the corners is tenths)
        flags = cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3
        _, K, distortion, _, _ = cv2.calibrateCamera([board.corners_B.astype(np.float32)] * len(seen), seen,
                                                     (camera.width, camera.height), camera.K.copy(), np.zeros(5),
                                                     flags=flags)
        k1, k2 = np.ravel(distortion)[:2]
        lenses[side] = np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], k1, k2])
    return lenses


def offset_joints(nominal: NominalModel, links: dict[Side, str]) -> list[str]:
    """The head joints whose encoder offsets the board views can tell (see :func:`calibrate_head_eye`)."""
    model = nominal.model
    head = {model.getJointId(name): name for name in nominal.profile.head.joints}
    own = {model.frames[nominal.frame_id(link)].parentJoint for link in links.values()}

    def below_another(joint: int) -> bool:
        parent = model.parents[joint]
        while parent > 0:
            if parent in head:
                return True
            parent = model.parents[parent]
        return False

    return [name for joint, name in head.items() if joint not in own and below_another(joint)]
