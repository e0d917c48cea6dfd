"""``dualservo calibrate arms``: each arm's kinematics from its hand's balls, seen by the robot's own eyes.

Beyond the paper, which needs no arm calibration near a fixation (eq. 1-2) but
follows forward kinematics wherever a hand is out of view. The robot moves one
arm at a time through seeded configurations around where it stands (joints within
``SPREAD_RAD``), fixates the hand, holds still, triangulates the hand's balls
(the wrist marker and the pose markers, ``perception.pose_markers``) and reads the
wrist sensor, which held still feels the hand's weight in its own axes. The fit
(:mod:`dualservo.calibration.arm_fit`) then gives each arm's corrections. Only the
robot boundary is used: arm and head velocities out, encoders, wrist wrenches and
stereo frames in. The result is applied by :class:`~dualservo.model.NominalModel`
(``arm_calibration`` in the settings).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from dualservo.calibration.arm_fit import BallView, fit_arms
from dualservo.calibration.collect import move_arm, move_head, still_view
from dualservo.control.settings import ForceSettings
from dualservo.errors import DualservoError
from dualservo.estimation.settings import EstimationSettings
from dualservo.gaze.ik import FixationIK
from dualservo.model.calibration import ArmCalibration
from dualservo.model.nominal import NominalModel
from dualservo.objects import ObjectCatalog
from dualservo.perception.head_eye import HeadEyeModel
from dualservo.perception.perceiver import Perception
from dualservo.perception.settings import PerceptionSettings
from dualservo.robot.backend import RobotBackend
from dualservo.robot.profile import SIDES, Side

SPREAD_RAD = 0.35  # how far each arm joint moves from where it stands [rad]
MARGIN_RAD = 0.1  # and never nearer its limits than this [rad]
# the balls found as the estimator finds a hand never fixed: the wrist marker within this of where the description
# puts it [m], the other balls within this of where the description's pattern puts them from the marker seen [m]
FIND_M, PATTERN_M = EstimationSettings().first_fix_radius, EstimationSettings().pose_marker_radius


def near_configuration(nominal: NominalModel, side: Side, start: np.ndarray, rng: np.random.Generator,
                       ) -> np.ndarray:
    """(n,) one arm's joints (profile order) within ``SPREAD_RAD`` of ``start``, ``MARGIN_RAD`` inside the limits."""
    columns = nominal.profile.index(nominal.profile.arms[side].joints)
    return np.clip(start + rng.uniform(-SPREAD_RAD, SPREAD_RAD, columns.size), nominal.lower[columns] + MARGIN_RAD,
                   nominal.upper[columns] - MARGIN_RAD)


def seen_balls(perception: Perception, nominal: NominalModel, side: Side, backend: RobotBackend) -> BallView | None:
    """Hold still and triangulate the hand's balls, found as the estimator finds them: the wrist marker the one of
    its colour nearest the description's prediction (within ``FIND_M``: an uncalibrated arm may be centimetres
    off), each other ball the one of its colour nearest where the description's pattern puts it from the marker
    seen (within ``PATTERN_M``); None unless all are seen."""
    frame, q, forces = still_view(backend)
    # the eyes placed by the mean reading, as the arm is (until 2026-12-25 by the one reading the frame carries)
    percept = perception.perceive(frame.with_readings(q), [])
    state = nominal.state(q)
    base = np.linalg.inv(state.T_world(nominal.profile.base_frame))
    predicted = np.array([state.T_world(name)[:3, 3] for name in nominal.profile.arms[side].marker_frames])
    found: list[np.ndarray] = []
    for colour, where in enumerate(predicted):
        if found:  # the pattern carried to the marker seen: the arm's error is mostly the hand's place
            where = found[0] + where - predicted[0]
        reach = PATTERN_M if found else FIND_M
        near = [m.position for m in percept.markers
                if m.colour == colour and np.linalg.norm(m.position - where) < reach]
        if not near:
            return None
        found.append(min(near, key=lambda p: float(np.linalg.norm(p - where))))
    balls = np.array(found) @ base[:3, :3].T + base[:3, 3]
    return BallView(q, balls, forces[side])


def calibrate_arms(backend: RobotBackend, nominal: NominalModel, head_eye: HeadEyeModel,
                   settings: PerceptionSettings, poses: int, rng: np.random.Generator,
                   force: ForceSettings | None = None) -> ArmCalibration:
    """The whole procedure: ``poses`` configurations of each arm in turn (``force``: the wrist sensors' guard,
    the controller's force settings), then the fit."""
    touched = {side: 0 for side in SIDES}
    views = {side: collect_arm_views(backend, nominal, head_eye, settings, side, poses, rng, force, touched)
             for side in SIDES}
    return fit_arms(nominal, views, touched)


def collect_arm_views(backend: RobotBackend, nominal: NominalModel, head_eye: HeadEyeModel,
                      settings: PerceptionSettings, side: Side, poses: int, rng: np.random.Generator,
                      force: ForceSettings | None = None, touched: dict[Side, int] | None = None,
                      ) -> list[BallView]:
    """Visit ``poses`` seeded configurations of one arm, look at its hand in each, keep the views of its balls.
    A configuration on the way to which the hand met something (the wrist sensor, :func:`move_arm`) is left
    out (counted in ``touched``), and the arm goes back to where it stood before the next. The arm and the head
    go back to where they stood."""
    profile = backend.profile
    if len(profile.arms[side].marker_frames) < 3:
        raise DualservoError(f"{side} arm: a calibration needs the hand's wrist marker and two pose markers")
    perception = Perception(nominal, dataclasses.replace(settings, hand_orientation="vision", focus=False),
                            ObjectCatalog(), head_eye)
    ik = FixationIK(nominal, head_eye)
    columns, head = profile.index(profile.arms[side].joints), profile.index(profile.head.joints)
    start = np.array(backend.read().q)
    views = []
    watch = (nominal, force if force is not None else ForceSettings())
    for _ in range(poses):
        if not move_arm(backend, side, near_configuration(nominal, side, start[columns], rng), watch=watch):
            if touched is not None:
                touched[side] += 1
            # pressed against something: the arm is not where its encoders say. It went back, but a finger may
            # still rest on what it met, and the next move would tare that away: it starts again where it stood
            move_arm(backend, side, start[columns])
            continue
        q = np.array(backend.read().q)
        centre = np.mean([nominal.state(q).T_world(f)[:3, 3] for f in profile.arms[side].marker_frames], axis=0)
        move_head(backend, nominal.clip(ik.solve(q, centre).q)[head])
        view = seen_balls(perception, nominal, side, backend)
        if view is not None:
            views.append(view)
    move_arm(backend, side, start[columns])
    move_head(backend, start[head])
    return views
