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


def _look(backend: SimBackend, profile: RobotProfile, head: tuple[float, ...]) -> None:
    """Put the head at ``head`` (see HEAD_CONFIGURATIONS), the forearms hanging down, out of every view."""
    q = backend.read().q.copy()
    for side in SIDES:
        q[profile.index(profile.arms[side].joints)] = np.radians([0, 0, 0, -90, 0, 0, 0])
    for joint, angle in zip(profile.head.gaze_joints, head, strict=True):
        q[profile.index([joint])[0]] = np.radians(angle)
    SimOperator(backend).place_robot(q)


@pytest.mark.parametrize("head", HEAD_CONFIGURATIONS)
def test_projection_hits_the_rendered_probe(head: tuple[float, ...], profile: RobotProfile,
                                            nominal: NominalModel) -> None:
    backend = SimBackend(settings(**{"sim.gap.preset": "off", "scene.objects": {}, "scene.probes": PROBES}),
                         profile)
    _look(backend, profile, head)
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


LENS_GAP = {"sim.gap.preset": "off", "sim.gap.focal_error_pct": 2.0, "sim.gap.principal_point_px": 6.0,
            "sim.gap.radial_distortion": 0.05}


@pytest.mark.parametrize("head", HEAD_CONFIGURATIONS[:2])
def test_true_lens_bends_the_image_as_opencv_projects(head: tuple[float, ...], profile: RobotProfile,
                                                      nominal: NominalModel) -> None:
    """With a lens error, each probe lands where ``cv2.projectPoints`` with the true K and k1 puts it, and not
    where the profile's pinhole does (the oracle is OpenCV's distortion model, not the remap that draws it)."""
    backend = SimBackend(settings(**{**LENS_GAP, "scene.objects": {}, "scene.probes": PROBES}), profile)
    _look(backend, profile, head)
    frame = next_frame(backend)
    cameras = stereo_from_state(nominal.state(frame.q_capture), profile.cameras)  # true poses: no other gap
    worst, pinhole_worst, matched = 0.0, 0.0, 0
    for side in SIDES:
        lens = backend.gap.lenses[profile.cameras[side].device]
        detected = _probe_centroids(frame.image(side))
        camera = cameras.camera(side)
        points = np.array(PROBES)[camera.in_view(np.array(PROBES), margin=20)]
        predicted = lens.project(camera.to_camera(points))
        gaps = np.linalg.norm(predicted[:, None] - predicted[None], axis=2) + np.eye(len(predicted)) * 1e9
        isolated = gaps.min(axis=1) > 12.0
        for uv, pinhole in zip(predicted[isolated], camera.project(points)[isolated], strict=True):
            k = int(np.argmin(np.linalg.norm(detected - uv, axis=1)))
            worst = max(worst, float(np.linalg.norm(detected[k] - uv)))
            pinhole_worst = max(pinhole_worst, float(np.linalg.norm(detected[k] - pinhole)))
            matched += 1
    backend.close()
    print(f"\nhead {head}: {matched} probes, worst against the true lens {worst:.3f} px, "
          f"against the profile's pinhole {pinhole_worst:.1f} px")
    assert matched >= 8
    assert worst <= 1.0
    assert pinhole_worst > 5.0


def test_distorted_camera_round_trips_and_matches_opencv() -> None:
    """``distort`` is OpenCV's projection of the ideal pixel's ray; ``undistort`` inverts it to 1e-6 px."""
    from dualservo.perception.camera import PinholeCamera

    K = np.array([[540.0, 0, 322.0], [0, 538.0, 236.0], [0, 0, 1]])
    distortion = np.array([-0.03, 0.01, 0, 0, 0])
    camera = PinholeCamera(K, 640, 480, np.eye(4), distortion)
    rng = np.random.default_rng(3)
    points = np.c_[rng.uniform(-0.4, 0.4, (50, 2)), np.ones(50)]  # rays over the whole image
    raw, _ = cv2.projectPoints(points.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, distortion)
    ideal = camera.project(points)
    np.testing.assert_allclose(camera.distort(ideal), raw.reshape(-1, 2), atol=1e-6)
    np.testing.assert_allclose(camera.undistort(raw.reshape(-1, 2)), ideal, atol=1e-6)
    assert np.abs(raw.reshape(-1, 2) - ideal).max() > 1.0  # the lens does bend them
    pinhole = PinholeCamera(K, 640, 480, np.eye(4))
    np.testing.assert_array_equal(pinhole.undistort(ideal), ideal)
