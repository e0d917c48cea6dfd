"""Head-eye calibration with moving eyes (paper II-C, after Welke et al.).

The robot looks at a fixed checkerboard from many eye and neck configurations.
Each view gives the board's corners in both images and the joint readings at
capture. From them we estimate, for each eye, the camera's pose on its eye
link, plus the board's (unknown, fixed) pose in the world:

1. per-view board poses per camera, its lens held: ``cv2.calibrateCamera``;
2. camera-on-link poses: ``cv2.calibrateHandEye`` (eye-in-hand: the eye link
   is the "gripper", the world the "base", the board the "target");
3. all of it refined together by minimizing the reprojection error of every
   corner in every view (``scipy.optimize.least_squares``), with the encoder
   offsets of the head joints the views can tell (``offset_joints``) if asked.

The lenses (focal lengths, principal point, radial distortion) come first, from
views of the board held in several places (:func:`calibrate_lenses`); they are
then held fixed. The RMS reprojection error of the nominal head-eye model (with
the board pose fitted to it) is reported next to the calibrated one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

from dualservo.calibration.lenses import Lenses, offset_joints
from dualservo.errors import DualservoError
from dualservo.geometry import pose_from_vector, pose_vector, transform
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.objects import CalibrationBoard
from dualservo.perception.head_eye import EyeCalibration, HeadEyeCalibration, HeadEyeModel
from dualservo.robot.profile import SIDES, Side


@dataclass(frozen=True, slots=True)
class BoardView:
    """The board as seen from one head configuration."""

    q: np.ndarray  # (nq,) encoder readings at capture
    corners: dict[Side, np.ndarray]  # (N, 2) corners per image, in the board model's order


@dataclass(frozen=True, slots=True)
class CalibrationResult:
    calibration: HeadEyeCalibration
    rms_before_px: float  # nominal head-eye model, board pose fitted
    rms_after_px: float
    views: int
    T_world_board: np.ndarray  # (4, 4) estimated board pose


class _Problem:
    """Reprojection residuals of all corners for eyes (pose on link, intrinsics), a board pose and the offsets
    (encoder - true angle) of the head joints at ``offset_index`` (configuration indices)."""

    def __init__(self, views: list[BoardView], nominal: NominalModel, board: CalibrationBoard,
                 links: dict[Side, str], offset_index: np.ndarray | None = None) -> None:
        self.state = nominal.state()
        self.views = views
        self.links = links
        self.corners_B = board.corners_B
        self.offset_index = np.zeros(0, int) if offset_index is None else np.asarray(offset_index, int)
        self._readings = self._link_poses(np.zeros(len(self.offset_index)))  # the eye links as read

    def _link_poses(self, offsets: np.ndarray) -> list[dict[Side, np.ndarray]]:
        poses = []
        for view in self.views:
            q = np.array(view.q, float)
            q[self.offset_index] -= offsets  # the true angle is the reading less the offset
            self.state.update(q)
            poses.append({side: self.state.T_world(self.links[side]) for side in SIDES})
        return poses

    def residuals(self, eyes: dict[Side, tuple[np.ndarray, np.ndarray]], T_world_board: np.ndarray,
                  offsets: np.ndarray | None = None) -> np.ndarray:
        """``eyes``: per side (T_link_camera (4, 4), (fx, fy, cx, cy, k1, k2)); ``offsets`` [rad]."""
        points_W = self.corners_B @ T_world_board[:3, :3].T + T_world_board[:3, 3]
        poses = self._readings if offsets is None else self._link_poses(offsets)
        out = []
        for side in SIDES:
            T_link_camera, (fx, fy, cx, cy, k1, k2) = eyes[side]
            for view, links in zip(self.views, poses, strict=True):
                if side not in view.corners:
                    continue
                T_world_link, corners = links[side], view.corners[side]
                T_camera_world = np.linalg.inv(T_world_link @ T_link_camera)
                x = points_W @ T_camera_world[:3, :3].T + T_camera_world[:3, 3]
                a, b = x[:, 0] / x[:, 2], x[:, 1] / x[:, 2]
                r2 = a * a + b * b
                radial = 1.0 + k1 * r2 + k2 * r2 * r2  # OpenCV's model without the tangential terms
                uv = np.c_[fx * a * radial + cx, fy * b * radial + cy]
                out.append((uv - corners).ravel())
        return np.concatenate(out)


Eyes = dict[Side, tuple[np.ndarray, np.ndarray]]  # per side (T_link_camera (4, 4), (fx, fy, cx, cy, k1, k2))


def calibrate_head_eye(views: list[BoardView], nominal: NominalModel, board: CalibrationBoard,
                       fit_head_offsets: bool = False, lenses: Lenses | None = None) -> CalibrationResult:
    """Estimate both eyes' mountings from board views (see the module docstring), with the intrinsics and
    distortion of ``lenses`` (from :func:`calibrate_lenses`) held fixed, or else the profile's ideal pinholes.
    The lenses are not fitted here: a board that stands in one place cannot tell the focal length from the
    camera's position along its axis well enough.

    With ``fit_head_offsets`` the encoder offsets of the head joints are estimated too: of every head joint but
    the eye links' own (a constant offset there is a turn of the camera on its link) and those nearest the
    root (a turn of everything the eyes see: the board's pose takes it). Weakly held to zero (1 px per degree),
    so that a joint the views do not turn stays put."""
    profile = nominal.profile
    usable = _usable_views(views)
    nominal_model = HeadEyeModel(nominal)
    links = {side: nominal_model.eyes[side].link_frame for side in SIDES}
    joints = offset_joints(nominal, links) if fit_head_offsets else []
    problem = _Problem(usable, nominal, board, links, profile.index(joints) if joints else None)
    initial, T_board0 = _initial_guess(usable, nominal, board, links, lenses)
    rms_before = _rms_nominal(problem, nominal_model, T_board0)
    eyes, T_world_board, offsets, rms_after = _refine(problem, initial, T_board0)
    calibrated = _eye_calibrations(eyes, links)
    calibration = HeadEyeCalibration(profile.name, calibrated["left"], calibrated["right"], len(usable),
                                     rms_before, rms_after,
                                     {j: float(np.degrees(d)) for j, d in zip(joints, offsets, strict=True)})
    return CalibrationResult(calibration, rms_before, rms_after, len(usable), T_world_board)


def _usable_views(views: list[BoardView]) -> list[BoardView]:
    """The views that see the board in both eyes; at least 6 of them."""
    usable = [v for v in views if all(side in v.corners for side in SIDES)]
    if len(usable) < 6:
        raise DualservoError(
            f"head-eye calibration needs at least 6 views of the board in both eyes, got {len(usable)}")
    return usable


def _initial_guess(usable: list[BoardView], nominal: NominalModel, board: CalibrationBoard,
                   links: dict[Side, str], lenses: Lenses | None = None) -> tuple[Eyes, np.ndarray]:
    """Per-eye start values from OpenCV (the lenses held fixed), and a first board pose (from the first eye's
    first view)."""
    state = nominal.state()
    object_points = [board.corners_B.astype(np.float32)] * len(usable)
    initial: Eyes = {}
    T_world_board_guesses = []
    for side in SIDES:
        camera = nominal.profile.cameras[side]
        image_points = [v.corners[side].astype(np.float32).reshape(-1, 1, 2) for v in usable]
        K = camera.K
        intrinsics = lenses[side] if lenses is not None else np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2], 0, 0])
        fx, fy, cx, cy, k1, k2 = intrinsics
        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_FOCAL_LENGTH
                 | cv2.CALIB_FIX_PRINCIPAL_POINT | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
        _, _, _, rvecs, tvecs = cv2.calibrateCamera(
            object_points, image_points, (camera.width, camera.height),
            np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]]), np.array([k1, k2, 0, 0, 0]), flags=flags)
        T_link_camera = _hand_eye(usable, state, links[side], rvecs, tvecs)
        initial[side] = (T_link_camera, np.asarray(intrinsics, float))
        for view, r, t in zip(usable, rvecs, tvecs, strict=True):
            state.update(view.q)
            T_camera_board = transform(cv2.Rodrigues(r)[0], np.ravel(t))
            T_world_board_guesses.append(state.T_world(links[side]) @ T_link_camera @ T_camera_board)
    return initial, T_world_board_guesses[0]


def _hand_eye(usable: list[BoardView], state: KinematicState, link: str, rvecs: Sequence[np.ndarray],
              tvecs: Sequence[np.ndarray]) -> np.ndarray:
    """T_link_camera from the link poses and the board-in-camera poses (eye-in-hand, Park's method)."""
    R_link, t_link = [], []
    for view in usable:
        state.update(view.q)
        T_world_link = state.T_world(link)
        R_link.append(T_world_link[:3, :3])
        t_link.append(T_world_link[:3, 3])
    R_camera_link, t_camera_link = cv2.calibrateHandEye(R_link, t_link, [cv2.Rodrigues(r)[0] for r in rvecs],
                                                        list(tvecs), method=cv2.CALIB_HAND_EYE_PARK)
    return transform(R_camera_link, np.ravel(t_camera_link))


def _rms_nominal(problem: _Problem, nominal_model: HeadEyeModel, T_board0: np.ndarray) -> float:
    """RMS reprojection error of the nominal model, with only the board pose fitted to it."""
    nominal_eyes = {side: (nominal_model.eyes[side].T_link_camera,
                           np.array([nominal_model.eyes[side].fx, nominal_model.eyes[side].fy,
                                     nominal_model.eyes[side].cx, nominal_model.eyes[side].cy, 0.0, 0.0]))
                    for side in SIDES}
    before = least_squares(lambda b: problem.residuals(nominal_eyes, pose_from_vector(b)), pose_vector(T_board0),
                           method="lm")
    return float(np.sqrt(np.mean(before.fun**2)))


def _refine(problem: _Problem, initial: Eyes, T_board0: np.ndarray) -> tuple[Eyes, np.ndarray, np.ndarray, float]:
    """Both eyes' mountings, the board pose and the problem's head offsets refined together (the lenses held);
    returns them and the RMS reprojection error (the offsets' prior left out)."""
    n = 6  # parameters per eye: its mounting
    m = len(problem.offset_index)
    prior = 1.0 / np.radians(1.0)  # [px per rad] of an offset's pull towards zero

    def unpack(x: np.ndarray) -> tuple[Eyes, np.ndarray, np.ndarray]:
        eyes = {side: (pose_from_vector(x[n * k : n * k + 6]), initial[side][1]) for k, side in enumerate(SIDES)}
        return eyes, pose_from_vector(x[2 * n : 2 * n + 6]), x[2 * n + 6 :]

    def residuals(x: np.ndarray) -> np.ndarray:
        eyes, T_world_board, offsets = unpack(x)
        return np.r_[problem.residuals(eyes, T_world_board, offsets if m else None), prior * offsets]

    x0 = np.concatenate([pose_vector(initial[s][0]) for s in SIDES] + [pose_vector(T_board0), np.zeros(m)])
    after = least_squares(residuals, x0, method="lm", x_scale="jac")
    eyes, T_world_board, offsets = unpack(after.x)
    corners = after.fun[: len(after.fun) - m]
    return eyes, T_world_board, offsets, float(np.sqrt(np.mean(corners**2)))


def _eye_calibrations(eyes: Eyes, links: dict[Side, str]) -> dict[Side, EyeCalibration]:
    calibrated = {}
    for side in SIDES:
        T_link_camera, (fx, fy, cx, cy, k1, k2) = eyes[side]
        K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        calibrated[side] = EyeCalibration.from_pose(links[side], T_link_camera, K, np.array([k1, k2]))
    return calibrated
