"""The head-eye model: where each eye camera is, given the joint readings (paper II-C).

A camera sits rigidly on its eye link. The nominal model takes that mounting
(and the intrinsics) from the description and profile; a head-eye calibration
(``dualservo calibrate head``) replaces both with measured values. Either way
the camera poses of a frame follow from the encoder readings at its capture.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dualservo import config
from dualservo.errors import SettingsError
from dualservo.geometry import pose_from_vector, pose_vector
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.robot.types import freeze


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

    @property
    def T_link_camera(self) -> np.ndarray:
        return pose_from_vector(np.r_[self.rotation_vector, self.translation])

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_pose(cls, link_frame: str, T_link_camera: np.ndarray, K: np.ndarray) -> EyeCalibration:
        r0, r1, r2, t0, t1, t2 = (float(v) for v in pose_vector(T_link_camera))
        return cls(link_frame, (t0, t1, t2), (r0, r1, r2), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                   float(K[1, 2]))


@dataclass(frozen=True, slots=True)
class HeadEyeCalibration:
    """A calibration file's content."""

    robot: str
    left: EyeCalibration
    right: EyeCalibration
    views: int = 0
    rms_before_px: float = 0.0
    rms_after_px: float = 0.0

    def eye(self, side: Side) -> EyeCalibration:
        return self.left if side == "left" else self.right

    @classmethod
    def load(cls, path: Path | str) -> HeadEyeCalibration:
        return config.build(cls, config.load_toml(Path(path)), source=str(path))

    def save(self, path: Path | str) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = ("Head-eye calibration written by `dualservo calibrate head` (paper II-C).\n"
                  "Per eye: the camera's pose on its eye link (translation [m], rotation vector [rad]) "
                  "and intrinsics [px].")
        path.write_text(config.dumps(self, header))
        return path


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

    def nominal_eye(self, side: Side) -> EyeCalibration:
        """The eye as the description and profile have it."""
        camera = self.profile.cameras[side]
        model = self.nominal.model
        link = model.frames[model.frames[self.nominal.frame_id(camera.frame)].parentFrame].name
        T_link_camera = self.nominal.state().T(link, camera.frame)
        return EyeCalibration.from_pose(link, T_link_camera, camera.K)

    def camera(self, state: KinematicState, side: Side) -> PinholeCamera:
        camera = self.profile.cameras[side]
        T_world_camera = state.T_world(self.eyes[side].link_frame) @ self._mounting[side]
        return PinholeCamera(self._K[side], camera.width, camera.height, freeze(T_world_camera))

    def stereo(self, state: KinematicState) -> StereoPair:
        return StereoPair(self.camera(state, "left"), self.camera(state, "right"))


def load_head_eye(nominal: NominalModel, path: str) -> HeadEyeModel:
    """The calibrated model from ``path``, or the nominal one when ``path`` is empty."""
    return HeadEyeModel(nominal, HeadEyeCalibration.load(path) if path else None)
