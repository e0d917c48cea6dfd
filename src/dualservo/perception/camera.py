"""Pinhole cameras placed by the nominal head-eye model (paper II-C).

Camera frames use OpenCV axes: x right, y down, z forward. A
:class:`PinholeCamera` is one eye at one instant: its intrinsics from the
profile (or a calibration) and its pose from the encoder readings at capture.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from dualservo.model.nominal import KinematicState
from dualservo.robot.profile import CameraProfile, Side
from dualservo.robot.types import frozen_array


@dataclass(frozen=True, slots=True)
class PinholeCamera:
    K: np.ndarray  # (3, 3) intrinsics [px]
    width: int  # [px]
    height: int  # [px]
    T_world_camera: np.ndarray  # (4, 4) pose in the world W

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", frozen_array(self.K, (3, 3), "K"))
        object.__setattr__(self, "T_world_camera", frozen_array(self.T_world_camera, (4, 4), "T_world_camera"))

    @property
    def T_camera_world(self) -> np.ndarray:
        R, t = self.T_world_camera[:3, :3], self.T_world_camera[:3, 3]
        T = np.eye(4)
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ t
        return T

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix K [R | t] from world points to pixels."""
        return self.K @ self.T_camera_world[:3, :]

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) points in camera coordinates [m]."""
        T = self.T_camera_world
        return np.atleast_2d(points_world) @ T[:3, :3].T + T[:3, 3]

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 2) pixel coordinates of world points (pixel centres at integers)."""
        T = self.T_camera_world
        rvec, _ = cv2.Rodrigues(T[:3, :3])
        pixels, _ = cv2.projectPoints(np.atleast_2d(points_world).astype(float), rvec, T[:3, 3], self.K, None)
        return pixels.reshape(-1, 2)

    def in_view(self, points_world: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) whether each point lies in front of the camera and inside the image."""
        depth = self.to_camera(points_world)[:, 2]
        uv = self.project(points_world)
        inside = (uv[:, 0] >= margin) & (uv[:, 0] <= self.width - 1 - margin)
        inside &= (uv[:, 1] >= margin) & (uv[:, 1] <= self.height - 1 - margin)
        return inside & (depth > 0)


def camera_from_state(state: KinematicState, camera: CameraProfile) -> PinholeCamera:
    """The eye camera where the nominal model puts it for ``state``."""
    return PinholeCamera(camera.K, camera.width, camera.height, state.T_world(camera.frame))


def stereo_from_state(state: KinematicState, cameras: dict[str, CameraProfile]) -> dict[Side, PinholeCamera]:
    return {"left": camera_from_state(state, cameras["left"]), "right": camera_from_state(state, cameras["right"])}
