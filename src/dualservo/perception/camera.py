"""Pinhole cameras placed by the nominal head-eye model (paper II-C).

Camera frames use OpenCV axes: x right, y down, z forward. A
:class:`PinholeCamera` is one eye at one instant: its intrinsics from the
profile (or a calibration) and its pose from the encoder readings at capture.

A calibrated eye may have lens distortion (OpenCV's model). Perception then
takes what it finds in an image to the ideal pinhole image first
(:meth:`PinholeCamera.undistort`), and everything after that (epipolar
checks, triangulation, model fits) works on ideal pixels; search boxes are
taken the other way (:meth:`PinholeCamera.distort`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from dualservo.geometry import transform
from dualservo.model.nominal import KinematicState
from dualservo.robot.profile import CameraProfile, Side
from dualservo.robot.types import freeze, frozen_array

_ITERATE = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-9)  # undistortion to convergence


@dataclass(frozen=True, slots=True)
class PinholeCamera:
    K: np.ndarray  # (3, 3) intrinsics [px]
    width: int  # [px]
    height: int  # [px]
    T_world_camera: np.ndarray  # (4, 4) pose in the world W
    distortion: np.ndarray | None = None  # (5,) OpenCV's (k1, k2, p1, p2, k3); None: an ideal pinhole
    T_camera_world: np.ndarray = field(init=False, repr=False)  # (4, 4) inverse pose, kept for speed
    P: np.ndarray = field(init=False, repr=False)  # (3, 4) projection K [R | t] from world points to pixels

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", frozen_array(self.K, (3, 3), "K"))
        object.__setattr__(self, "T_world_camera", frozen_array(self.T_world_camera, (4, 4), "T_world_camera"))
        if self.distortion is not None:
            object.__setattr__(self, "distortion", frozen_array(self.distortion, (5,), "distortion"))
        R, t = self.T_world_camera[:3, :3], self.T_world_camera[:3, 3]
        T = transform(R.T, -R.T @ t)
        object.__setattr__(self, "T_camera_world", freeze(T))
        object.__setattr__(self, "P", freeze(self.K @ T[:3, :]))

    def to_camera(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) points in camera coordinates [m]."""
        T = self.T_camera_world
        return np.atleast_2d(points_world) @ T[:3, :3].T + T[:3, 3]

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 2) pixel coordinates of world points (pixel centres at integers; no distortion)."""
        x = self.to_camera(points_world)
        uv = x[:, :2] / x[:, 2:3]
        uv *= (self.K[0, 0], self.K[1, 1])
        uv += (self.K[0, 2], self.K[1, 2])
        return uv

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) ideal pinhole pixels of the image's pixels ``uv`` (N, 2) (as they are without distortion)."""
        if self.distortion is None:
            return np.asarray(uv, float)
        return cv2.undistortPoints(np.asarray(uv, np.float64).reshape(-1, 1, 2), self.K, self.distortion, R=None,
                                   P=self.K, criteria=_ITERATE).reshape(-1, 2)

    def distort(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) image pixels of ideal pinhole pixels ``uv`` (N, 2): the inverse of :meth:`undistort`."""
        if self.distortion is None:
            return np.asarray(uv, float)
        x = np.c_[(np.atleast_2d(uv) - self.K[:2, 2]) / (self.K[0, 0], self.K[1, 1]), np.ones(len(np.atleast_2d(uv)))]
        raw, _ = cv2.projectPoints(x.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), self.K, self.distortion)
        return raw.reshape(-1, 2)

    def in_view(self, points_world: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) whether each point lies in front of the camera and inside the image."""
        depth = self.to_camera(points_world)[:, 2]
        uv = self.project(points_world)
        inside = (uv[:, 0] >= margin) & (uv[:, 0] <= self.width - 1 - margin)
        inside &= (uv[:, 1] >= margin) & (uv[:, 1] <= self.height - 1 - margin)
        return inside & (depth > 0)


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True, slots=True)
class StereoPair:
    """Two cameras at one instant; the eyes may be verged, so the pair is generally not rectified."""

    left: PinholeCamera
    right: PinholeCamera
    F: np.ndarray = field(init=False, repr=False)  # (3, 3) fundamental matrix: x_right^T F x_left = 0

    def __post_init__(self) -> None:
        T_right_left = self.right.T_camera_world @ self.left.T_world_camera
        E = skew(T_right_left[:3, 3]) @ T_right_left[:3, :3]
        F = np.linalg.inv(self.right.K).T @ E @ np.linalg.inv(self.left.K)
        object.__setattr__(self, "F", frozen_array(F))

    def camera(self, side: Side) -> PinholeCamera:
        return self.left if side == "left" else self.right

    def epipolar_distance(self, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
        """(N,) symmetric distance [px] of pixel pairs from each other's epipolar lines."""
        F = self.F
        xl = np.c_[np.atleast_2d(uv_left), np.ones(len(np.atleast_2d(uv_left)))]
        xr = np.c_[np.atleast_2d(uv_right), np.ones(len(np.atleast_2d(uv_right)))]
        lines_right = xl @ F.T  # epipolar lines of left pixels in the right image
        lines_left = xr @ F
        algebraic = np.abs(np.sum(xr * lines_right, axis=1))
        d_right = algebraic / np.hypot(lines_right[:, 0], lines_right[:, 1])
        d_left = algebraic / np.hypot(lines_left[:, 0], lines_left[:, 1])
        return np.maximum(d_left, d_right)

    def epipolar_line(self, uv: np.ndarray, in_side: Side) -> np.ndarray:
        """(3,) line (a, b, c), a u + b v + c = 0, in image ``in_side`` for a pixel of the other image."""
        x = np.r_[uv, 1.0]
        line = self.F @ x if in_side == "right" else self.F.T @ x
        return line / np.hypot(line[0], line[1])

    def triangulate(self, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
        """(N, 3) world points from pixel pairs (linear triangulation, cv2.triangulatePoints)."""
        left = np.atleast_2d(uv_left).astype(float).T
        right = np.atleast_2d(uv_right).astype(float).T
        homogeneous = cv2.triangulatePoints(self.left.P, self.right.P, left, right)
        return (homogeneous[:3] / homogeneous[3]).T

    def reprojection_error(self, points: np.ndarray, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
        """(N,) larger of the two image distances [px] between projected points and pixels."""
        e_left = np.linalg.norm(self.left.project(points) - np.atleast_2d(uv_left), axis=1)
        e_right = np.linalg.norm(self.right.project(points) - np.atleast_2d(uv_right), axis=1)
        return np.maximum(e_left, e_right)


def camera_from_state(state: KinematicState, camera: CameraProfile) -> PinholeCamera:
    """The eye camera where the nominal model puts it for ``state``."""
    return PinholeCamera(camera.K, camera.width, camera.height, state.T_world(camera.frame))


def stereo_from_state(state: KinematicState, cameras: dict[str, CameraProfile]) -> StereoPair:
    return StereoPair(camera_from_state(state, cameras["left"]), camera_from_state(state, cameras["right"]))
