"""Head-eye calibration with moving eyes (paper II-C, after Welke et al.).

The robot looks at a fixed checkerboard from many eye and neck configurations.
Each view gives the board's corners in both images and the joint readings at
capture. From them we estimate, for each eye, the intrinsics and the camera's
pose on its eye link, plus the board's (unknown, fixed) pose in the world:

1. intrinsics and per-view board poses per camera: ``cv2.calibrateCamera``;
2. camera-on-link poses: ``cv2.calibrateHandEye`` (eye-in-hand: the eye link
   is the "gripper", the world the "base", the board the "target");
3. all of it refined together by minimizing the reprojection error of every
   corner in every view (``scipy.optimize.least_squares``).

The RMS reprojection error of the nominal head-eye model (with the board pose
fitted to it) is reported next to the calibrated one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares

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
    """Reprojection residuals of all corners for eyes (pose on link, intrinsics) and a board pose."""

    def __init__(self, views: list[BoardView], nominal: NominalModel, board: CalibrationBoard,
                 links: dict[Side, str]) -> None:
        state = nominal.state()
        self.corners_B = board.corners_B
        self.observations: dict[Side, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in SIDES}
        for view in views:
            state.update(view.q)
            for side in SIDES:
                if side in view.corners:
                    self.observations[side].append((state.T_world(links[side]), view.corners[side]))

    def residuals(self, eyes: dict[Side, tuple[np.ndarray, np.ndarray]], T_world_board: np.ndarray) -> np.ndarray:
        """``eyes``: per side (T_link_camera (4, 4), (fx, fy, cx, cy))."""
        points_W = self.corners_B @ T_world_board[:3, :3].T + T_world_board[:3, 3]
        out = []
        for side in SIDES:
            T_link_camera, (fx, fy, cx, cy) = eyes[side]
            for T_world_link, corners in self.observations[side]:
                T_camera_world = np.linalg.inv(T_world_link @ T_link_camera)
                x = points_W @ T_camera_world[:3, :3].T + T_camera_world[:3, 3]
                uv = np.c_[fx * x[:, 0] / x[:, 2] + cx, fy * x[:, 1] / x[:, 2] + cy]
                out.append((uv - corners).ravel())
        return np.concatenate(out)


Eyes = dict[Side, tuple[np.ndarray, np.ndarray]]  # per side (T_link_camera (4, 4), (fx, fy, cx, cy))


def calibrate_head_eye(views: list[BoardView], nominal: NominalModel, board: CalibrationBoard,
                       fit_intrinsics: bool = False) -> CalibrationResult:
    """Estimate both eyes' mountings (and, if asked, intrinsics) from board views (see the module docstring).

    From one board at one distance, the focal length and the camera's position
    along its axis are hard to tell apart, so by default the intrinsics stay as
    the profile gives them (a lab calibrates them separately, with the board at
    many distances).
    """
    profile = nominal.profile
    usable = _usable_views(views)
    nominal_model = HeadEyeModel(nominal)
    links = {side: nominal_model.eyes[side].link_frame for side in SIDES}
    problem = _Problem(usable, nominal, board, links)
    initial, T_board0 = _initial_guess(usable, nominal, board, links, fit_intrinsics)
    rms_before = _rms_nominal(problem, nominal_model, T_board0)
    eyes, T_world_board, rms_after = _refine(problem, initial, T_board0, fit_intrinsics)
    calibrated = _eye_calibrations(eyes, links)
    calibration = HeadEyeCalibration(profile.name, calibrated["left"], calibrated["right"], len(usable),
                                     rms_before, rms_after)
    return CalibrationResult(calibration, rms_before, rms_after, len(usable), T_world_board)


def _usable_views(views: list[BoardView]) -> list[BoardView]:
    """The views that see the board in both eyes; at least 6 of them."""
    usable = [v for v in views if all(side in v.corners for side in SIDES)]
    if len(usable) < 6:
        raise DualservoError(
            f"head-eye calibration needs at least 6 views of the board in both eyes, got {len(usable)}")
    return usable


def _initial_guess(usable: list[BoardView], nominal: NominalModel, board: CalibrationBoard,
                   links: dict[Side, str], fit_intrinsics: bool) -> tuple[Eyes, np.ndarray]:
    """Per-eye start values from OpenCV, and a first board pose (from the first eye's first view)."""
    state = nominal.state()
    object_points = [board.corners_B.astype(np.float32)] * len(usable)
    initial: Eyes = {}
    T_world_board_guesses = []
    for side in SIDES:
        camera = nominal.profile.cameras[side]
        image_points = [v.corners[side].astype(np.float32).reshape(-1, 1, 2) for v in usable]
        flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1
                 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
        if not fit_intrinsics:
            flags |= cv2.CALIB_FIX_FOCAL_LENGTH | cv2.CALIB_FIX_PRINCIPAL_POINT
        _, K, _, rvecs, tvecs = cv2.calibrateCamera(object_points, image_points, (camera.width, camera.height),
                                                    camera.K.copy(), np.zeros(5), flags=flags)
        T_link_camera = _hand_eye(usable, state, links[side], rvecs, tvecs)
        initial[side] = (T_link_camera, np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]]))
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
                                     nominal_model.eyes[side].cx, nominal_model.eyes[side].cy])) for side in SIDES}
    before = least_squares(lambda b: problem.residuals(nominal_eyes, pose_from_vector(b)), pose_vector(T_board0),
                           method="lm")
    return float(np.sqrt(np.mean(before.fun**2)))


def _refine(problem: _Problem, initial: Eyes, T_board0: np.ndarray,
            fit_intrinsics: bool) -> tuple[Eyes, np.ndarray, float]:
    """Both eyes (and the board pose) refined together; returns them and the RMS reprojection error."""
    n = 10 if fit_intrinsics else 6  # parameters per eye

    def unpack(x: np.ndarray) -> tuple[Eyes, np.ndarray]:
        eyes = {side: (pose_from_vector(x[n * k : n * k + 6]),
                       x[n * k + 6 : n * k + 10] if fit_intrinsics else initial[side][1])
                for k, side in enumerate(SIDES)}
        return eyes, pose_from_vector(x[2 * n : 2 * n + 6])

    x0 = np.concatenate([np.r_[pose_vector(initial[s][0]), initial[s][1]][:n] for s in SIDES]
                        + [pose_vector(T_board0)])
    after = least_squares(lambda x: problem.residuals(*unpack(x)), x0, method="lm", x_scale="jac")
    eyes, T_world_board = unpack(after.x)
    return eyes, T_world_board, float(np.sqrt(np.mean(after.fun**2)))


def _eye_calibrations(eyes: Eyes, links: dict[Side, str]) -> dict[Side, EyeCalibration]:
    calibrated = {}
    for side in SIDES:
        T_link_camera, (fx, fy, cx, cy) = eyes[side]
        K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        calibrated[side] = EyeCalibration.from_pose(links[side], T_link_camera, K)
    return calibrated
