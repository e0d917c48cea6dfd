"""Collecting views for the calibrations: the head (and for the arms' calibration an arm) moves through seeded
configurations and looks.

Only the robot boundary is used: joint velocities out, encoder readings, wrist
wrenches and stereo frames in. The board must be in view of the starting gaze.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dualservo.calibration.board import detect_board
from dualservo.calibration.head_eye import BoardView
from dualservo.control.force import ExternalForce
from dualservo.control.settings import ForceSettings
from dualservo.errors import DualservoError
from dualservo.gaze.ik import FixationIK
from dualservo.model.nominal import NominalModel
from dualservo.objects import CalibrationBoard
from dualservo.perception.camera import stereo_from_state
from dualservo.perception.head_eye import HeadEyeModel
from dualservo.robot.backend import RobotBackend
from dualservo.robot.profile import SIDES, Side
from dualservo.robot.types import Command, StereoFrame

SPREAD_DEG = (15.0, 25.0)  # how far the neck turns from the starting gaze: pitch, yaw [deg]
OFF_CENTRE_PX = 60.0  # how far off each image centre the board's centre may land [px]


def move_head(backend: RobotBackend, target: np.ndarray, tolerance: float = np.radians(0.05),
              gain: float = 15.0, timeout_s: float = 5.0) -> np.ndarray:
    """Drive the head joints to ``target`` (profile order) with a clipped P law; return the reached angles."""
    profile = backend.profile
    index = profile.index(profile.head.joints)
    limit = profile.head_max_velocity
    zero = Command.zero(profile)
    for _ in range(int(timeout_s / backend.control_period)):
        error = target - backend.read().q[index]
        if np.max(np.abs(error)) < tolerance:
            break
        backend.send(Command(arms=zero.arms, head=np.clip(gain * error, -limit, limit), hip=zero.hip,
                             platform_twist=zero.platform_twist, hands=zero.hands))
        backend.step()
    backend.send(zero)
    return np.asarray(backend.read().q[index])


def move_arm(backend: RobotBackend, side: Side, target: np.ndarray, gain: float = 3.0, top: float = 0.5,
             timeout_s: float = 3.0, tolerance: float = 1e-3, watch: tuple[NominalModel, ForceSettings] | None = None,
             settle_s: float = 0.1, acceleration: float = 2.0) -> bool:
    """Drive one arm's joints (profile order) to ``target`` with a clipped P law on the encoders, each joint's
    speed changing by at most ``acceleration`` [rad/s^2], until within ``tolerance`` or for ``timeout_s``; False if
    the hand met something on the way. (A step to full speed from standstill jolts the hand: its inertia reads
    on the wrist sensor as a push of 9 N on PR2.)

    ``watch`` = (model, force settings): the wrist sensor guards the move. The arm holds still for ``settle_s``,
    the hand's load is tared, and the change, turned into world axes by the model's kinematics, is the external
    force (``control/force.py``); beyond the force safety's threshold the hand has met something (the counter, the
    robot's own body), and the arm goes back to where the move started (that move unguarded: it heads back the way
    it came, each joint on its own). The encoders read the motors, so an arm pressed against something reads where
    it was sent, not where it is. A hand already pressed where the move starts has that load tared away.
    """
    profile = backend.profile
    columns = profile.index(profile.arms[side].joints)
    zero = Command.zero(profile)
    model, force = (watch[0], ExternalForce(watch[1])) if watch is not None else (None, None)
    if model is not None and force is not None:
        backend.send(zero)
        for _ in range(int(round(settle_s / backend.control_period))):
            backend.step()
        force.tare(_sensor_axes(model, backend, side), np.asarray(backend.read().wrenches[side].force))
    origin, speed, change = backend.read().q[columns], np.zeros(columns.size), acceleration * backend.control_period
    for _ in range(int(timeout_s / backend.control_period)):
        reading = backend.read()
        if force is not None and model is not None:
            wrench = np.asarray(reading.wrenches[side].force)
            pushed = force.update(reading.time, _sensor_axes(model, backend, side), wrench)
            if np.linalg.norm(pushed) > force.settings.safety_threshold:
                move_arm(backend, side, origin, gain, top, timeout_s, tolerance, acceleration=acceleration)
                return False
        error = target - reading.q[columns]
        if np.max(np.abs(error)) < tolerance:
            break
        speed = speed + np.clip(np.clip(gain * error, -top, top) - speed, -change, change)
        backend.send(dataclasses.replace(zero, arms={**zero.arms, side: speed}))
        backend.step()
    backend.send(zero)
    return True


def _sensor_axes(nominal: NominalModel, backend: RobotBackend, side: Side) -> np.ndarray:
    """(3, 3) the wrist sensor's axes in the world, from the encoders (the model's forward kinematics)."""
    return nominal.state(backend.read().q).T_world(backend.profile.arms[side].ft_frame)[:3, :3]


def still_frame(backend: RobotBackend, settle_s: float = 0.2, average_s: float = 0.3) -> tuple[StereoFrame, np.ndarray]:
    """Hold still; return the first frame captured after ``settle_s`` and the mean encoder reading.

    While nothing moves, every reading measures the same angles, so their mean
    over ``average_s`` is a better reading of the capture configuration than the
    single one the frame carries.
    """
    frame, q, _ = still_view(backend, settle_s, average_s)
    return frame, q


def still_view(backend: RobotBackend, settle_s: float = 0.2, average_s: float = 0.3,
               ) -> tuple[StereoFrame, np.ndarray, dict[Side, np.ndarray]]:
    """:func:`still_frame`, and each wrist sensor's mean force over the same readings [N], its own axes: held
    still, what it reads is the hand's weight (and the sensor's bias)."""
    zero = Command.zero(backend.profile)
    start = backend.read().time
    readings: list[np.ndarray] = []
    forces: dict[Side, list[np.ndarray]] = {side: [] for side in SIDES}
    frame: StereoFrame | None = None
    while frame is None or backend.read().time < start + settle_s + average_s:
        backend.send(zero)
        backend.step()
        reading = backend.read()
        if reading.time >= start + settle_s:
            readings.append(np.asarray(reading.q))
            for side in SIDES:
                forces[side].append(np.asarray(reading.wrenches[side].force))
            if frame is None and reading.stereo is not None and reading.stereo.capture_time >= start + settle_s:
                frame = reading.stereo
    return frame, np.mean(readings, axis=0), {side: np.mean(f, axis=0) for side, f in forces.items()}


def gaze_configurations(backend: RobotBackend, nominal: NominalModel, target_world: np.ndarray, count: int,
                        rng: np.random.Generator, off_centre_px: float = OFF_CENTRE_PX) -> list[np.ndarray]:
    """``count`` head configurations looking at ``target_world`` from varied neck poses.

    The neck turns by up to ``SPREAD_DEG``; the eyes then fixate the target, off
    centre by up to ``off_centre_px``, so the eye links turn about every head axis
    while the board stays in view. That is what makes the cameras' mountings
    observable; a larger ``off_centre_px`` takes the board out to the image's
    corners, where the lens shows its distortion (views that lose it are dropped).
    """
    profile = backend.profile
    head = profile.head
    ik = FixationIK(nominal, HeadEyeModel(nominal))
    start = np.asarray(backend.read().q)
    spread = profile.index((head.support or head.fixation)[:2])  # a neck's pitch and yaw; else the pan-tilt's
    configurations = [start[profile.index(head.joints)].copy()]
    for _ in range(count - 1):
        q = start.copy()
        for joint, degrees in zip(spread, SPREAD_DEG, strict=False):
            q[joint] += np.radians(rng.uniform(-1, 1) * degrees)
        offsets = rng.uniform(-1, 1, (2, 2)) * off_centre_px
        fixation = ik.solve(nominal.clip(q), target_world, offsets, allow_neck=False)
        configurations.append(fixation.q[profile.index(head.joints)])
    return configurations


def board_centre(frame: StereoFrame, nominal: NominalModel, board: CalibrationBoard) -> np.ndarray | None:
    """Where the board is, roughly (nominal head-eye model): the triangulated centre of its corners."""
    corners = {side: detect_board(frame.image(side), board) for side in SIDES}
    if corners["left"] is None or corners["right"] is None:
        return None
    stereo = stereo_from_state(nominal.state(frame.q_capture), nominal.profile.cameras)
    return stereo.triangulate(corners["left"].mean(axis=0), corners["right"].mean(axis=0))[0]


def collect_views(backend: RobotBackend, board: CalibrationBoard, configurations: list[np.ndarray],
                  lower: np.ndarray, upper: np.ndarray) -> list[BoardView]:
    """Visit each configuration (clipped to the head limits ``lower``, ``upper``) and keep the board views."""
    views = []
    for target in configurations:
        move_head(backend, np.clip(target, lower, upper))
        frame, q = still_frame(backend)
        corners = {}
        for side in SIDES:
            found = detect_board(frame.image(side), board)
            if found is not None:
                corners[side] = found
        if corners:
            views.append(BoardView(q, corners))
    if not views:
        raise DualservoError("the calibration board is not in view of the starting gaze; place it in front of the head")
    return views
