"""The head-eye model: where each eye camera is, given the joint readings (paper II-C).

A camera sits rigidly on its eye link. The nominal model takes that mounting
(and the intrinsics) from the description and profile; a head-eye calibration
(``dualservo calibrate head``) replaces both with measured values. Either way
the camera poses of a frame follow from the encoder readings at its capture.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from dualservo.errors import SettingsError
from dualservo.geometry import pose_from_vector, pose_vector
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.robot.types import freeze
from dualservo.tomlfile import TomlFile


@dataclass(frozen=True, slots=True)
class EyeCalibration:
    """One eye as calibrated: intrinsics and the camera's pose on its link."""

    link_frame: str
    translation: tuple[float, float, float]  # of T_link_camera [m]
    rotation_vector: tuple[float, float, float]  # of T_link_camera [rad]
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0  # radial distortion (OpenCV's model); zero: an ideal pinhole
    k2: float = 0.0

    @property
    def distortion(self) -> np.ndarray | None:
        """(5,) OpenCV distortion coefficients, or None for an ideal pinhole."""
        return None if self.k1 == self.k2 == 0.0 else np.array([self.k1, self.k2, 0.0, 0.0, 0.0])

    @property
    def T_link_camera(self) -> np.ndarray:
        return pose_from_vector(np.r_[self.rotation_vector, self.translation])

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_pose(cls, link_frame: str, T_link_camera: np.ndarray, K: np.ndarray,
                  distortion: np.ndarray | None = None) -> EyeCalibration:
        r0, r1, r2, t0, t1, t2 = (float(v) for v in pose_vector(T_link_camera))
        k1, k2 = (0.0, 0.0) if distortion is None else (float(distortion[0]), float(distortion[1]))
        return cls(link_frame, (t0, t1, t2), (r0, r1, r2), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                   float(K[1, 2]), k1, k2)


@dataclass(frozen=True, slots=True)
class HeadEyeCalibration(TomlFile):
    """A calibration file's content."""

    HEADER: ClassVar[str] = (
        "Head-eye calibration written by `dualservo calibrate head` (paper II-C).\n"
        "Per eye: the camera's pose on its eye link (translation [m], rotation vector [rad]) "
        "and intrinsics [px], radial distortion k1, k2 (OpenCV's model);\n"
        "the head joints' encoder offsets [deg]."
    )

    robot: str
    left: EyeCalibration
    right: EyeCalibration
    views: int = 0
    rms_before_px: float = 0.0
    rms_after_px: float = 0.0
    head_joint_offsets_deg: dict[str, float] = field(default_factory=dict)  # encoder - true angle, per joint

    def eye(self, side: Side) -> EyeCalibration:
        return self.left if side == "left" else self.right


class HeadEyeModel:
    """Camera poses and intrinsics for a joint reading, nominal or calibrated."""

    def __init__(self, nominal: NominalModel, calibration: HeadEyeCalibration | None = None) -> None:
        self.nominal = nominal
        self.profile: RobotProfile = nominal.profile
        if calibration is not None and calibration.robot != self.profile.name:
            raise SettingsError(
                f"the head-eye calibration is for robot {calibration.robot!r}, not {self.profile.name!r}"
            )
        self.calibration = calibration
        self.eyes = {side: calibration.eye(side) if calibration else self.nominal_eye(side) for side in SIDES}
        for eye in self.eyes.values():
            nominal.frame_id(eye.link_frame)  # fails clearly on an unknown frame
        # The mountings and intrinsics are constant: built once, not on every camera asked for.
        self._mounting = {side: freeze(eye.T_link_camera) for side, eye in self.eyes.items()}
        self._K = {side: freeze(eye.K) for side, eye in self.eyes.items()}
        self._distortion = {side: eye.distortion for side, eye in self.eyes.items()}
        self._offsets = np.zeros(self.profile.nq)  # encoder - true angle of the head joints
        for joint, degrees in (calibration.head_joint_offsets_deg if calibration else {}).items():
            self._offsets[self.profile.index([joint])[0]] = np.radians(degrees)
        self._true = nominal.state() if np.any(self._offsets) else None  # the head as it truly stands

    def nominal_eye(self, side: Side) -> EyeCalibration:
        """The eye as the description and profile have it."""
        camera = self.profile.cameras[side]
        model = self.nominal.model
        link = model.frames[model.frames[self.nominal.frame_id(camera.frame)].parentFrame].name
        T_link_camera = self.nominal.state().T(link, camera.frame)
        return EyeCalibration.from_pose(link, T_link_camera, camera.K)

    def true_angles(self, q: np.ndarray) -> np.ndarray:
        """The joint vector with the calibrated head encoder offsets taken off (``q`` itself without any)."""
        return q if self._true is None else q - self._offsets

    def _head(self, state: KinematicState) -> KinematicState:
        """The state with the head joints at their true angles (the calibrated offsets taken off)."""
        if self._true is None:
            return state
        self._true.update(self.true_angles(state.q))
        return self._true

    def camera(self, state: KinematicState, side: Side) -> PinholeCamera:
        return self._camera(self._head(state), side)

    def _camera(self, state: KinematicState, side: Side) -> PinholeCamera:
        camera = self.profile.cameras[side]
        T_world_camera = state.T_world(self.eyes[side].link_frame) @ self._mounting[side]
        return PinholeCamera(self._K[side], camera.width, camera.height, freeze(T_world_camera),
                             self._distortion[side])

    def stereo(self, state: KinematicState) -> StereoPair:
        head = self._head(state)
        return StereoPair(self._camera(head, "left"), self._camera(head, "right"))


def load_head_eye(nominal: NominalModel, path: str) -> HeadEyeModel:
    """The calibrated model from ``path``, or the nominal one when ``path`` is empty."""
    return HeadEyeModel(nominal, HeadEyeCalibration.load(path) if path else None)
