"""The default start shows everything the experiments need, in both eyes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from dualservo.robot import SIDES, RobotProfile
from dualservo.sim import SimBackend
from tests.conftest import settings

# Hue ranges in OpenCV's 0..180 scale, with saturation and value floors (independent of perception).
COLOURS = {
    "red marker": ((0, 6), (174, 180)),
    "green handle": ((50, 75),),
    "blue cup": ((105, 125),),
    "orange carton": ((10, 22),),
}
MIN_AREA = {"red marker": 30, "green handle": 150, "blue cup": 400, "orange carton": 400}
EXPECTED_BLOBS = {"red marker": 2, "green handle": 2, "blue cup": 1, "orange carton": 1}


def _blobs(image: np.ndarray, colour: str) -> int:
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    mask = np.zeros(image.shape[:2], np.uint8)
    for lo, hi in COLOURS[colour]:
        mask |= cv2.inRange(hsv, (lo, 120, 60), (hi, 255, 255))
    count, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    return sum(1 for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= MIN_AREA[colour])


@pytest.mark.parametrize("gap", ["off", "default"])
def test_default_start_shows_handles_cup_carton_and_both_markers(gap: str, profile: RobotProfile) -> None:
    backend = SimBackend(settings(**{"sim.gap.preset": gap}), profile)
    while backend.read().stereo is None:
        backend.step()
    frame = backend.read().stereo
    assert frame is not None
    for side in SIDES:
        for colour, expected in EXPECTED_BLOBS.items():
            assert _blobs(frame.image(side), colour) == expected, f"{side} eye, {colour}"
    backend.close()


def test_the_colour_check_can_fail(profile: RobotProfile) -> None:
    """Without the objects the same check finds no cup: it is not vacuous."""
    backend = SimBackend(settings(**{"scene.objects": {}}), profile)
    while backend.read().stereo is None:
        backend.step()
    frame = backend.read().stereo
    assert frame is not None
    assert _blobs(frame.left, "blue cup") == 0
    assert _blobs(frame.left, "green handle") == 0
    backend.close()
