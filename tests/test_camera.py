"""Camera convention: the nominal camera model projects world points onto the rendered pixels."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from dualservo.model import NominalModel
from dualservo.perception import stereo_from_state
from dualservo.robot import SIDES, RobotProfile
from dualservo.sim import SimBackend
from dualservo.sim.operator import SimOperator
from tests.conftest import next_frame, settings

PROBES = [(x, y, z) for x in (0.5, 0.65, 0.8) for y in (-0.2, -0.05, 0.1, 0.25) for z in (1.05, 1.2)]

# (neck pitch, neck yaw, eye tilt, left pan, right pan) [deg]; the last rows verge the eyes strongly.
HEAD_CONFIGURATIONS = [
    (-25.0, 0.0, 40.0, 3.0, -3.0),
    (-10.0, 15.0, 30.0, 0.0, 0.0),
    (-30.0, -10.0, 20.0, 12.0, -12.0),
    (-20.0, 5.0, 35.0, 20.0, -5.0),
    (-15.0, -20.0, 25.0, -8.0, -22.0),
]


def _probe_centroids(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., k].astype(int) for k in range(3))
    mask = ((r > 150) & (g > 150) & (b < 90)).astype(np.uint8)  # the self-lit yellow probes
    count, _, stats, centroids = cv2.connectedComponentsWithStats(mask)
    keep = [k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= 4]
    return centroids[keep]


@pytest.mark.parametrize("head", HEAD_CONFIGURATIONS)
def test_projection_hits_the_rendered_probe(head: tuple[float, ...], profile: RobotProfile,
                                            nominal: NominalModel) -> None:
    backend = SimBackend(settings(**{"sim.gap.preset": "off", "scene.objects": {}, "scene.probes": PROBES}),
                         profile)
    q = backend.read().q.copy()
    for side in SIDES:  # forearms hanging down, out of every view
        q[profile.index(profile.arms[side].joints)] = np.radians([0, 0, 0, -90, 0, 0, 0])
    roles = profile.head
    for joint, angle in zip((roles.neck_pitch, roles.neck_yaw, roles.eye_tilt, roles.eye_pan_left,
                             roles.eye_pan_right), head, strict=True):
        q[profile.index([joint])[0]] = np.radians(angle)
    SimOperator(backend).place_robot(q)
    frame = next_frame(backend)  # captured after the placement (the gap is off: no sag, no latency)
    cameras = stereo_from_state(nominal.state(frame.q_capture), profile.cameras)
    worst, matched = 0.0, 0
    for side in SIDES:
        detected = _probe_centroids(frame.image(side))
        camera = cameras.camera(side)
        predicted = camera.project(np.array(PROBES))[camera.in_view(np.array(PROBES), margin=8)]
        # Probes whose images overlap another's merge into one blob; check only isolated ones.
        gaps = np.linalg.norm(predicted[:, None] - predicted[None], axis=2) + np.eye(len(predicted)) * 1e9
        isolated = predicted[gaps.min(axis=1) > 12.0]
        for uv in isolated:
            distance = np.linalg.norm(detected - uv, axis=1).min()
            worst = max(worst, float(distance))
            matched += 1
        everywhere = camera.project(np.array(PROBES))
        for blob in detected:  # and nothing is seen where no probe should be
            assert np.linalg.norm(everywhere - blob, axis=1).min() < 8.0, f"{side}: unexpected blob at {blob}"
    backend.close()
    print(f"\nhead {head}: {matched} probes, worst reprojection {worst:.3f} px")
    assert matched >= 8
    assert worst <= 1.0
