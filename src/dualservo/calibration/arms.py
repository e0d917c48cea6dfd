"""``dualservo calibrate arms``: each arm's kinematics from its hand's balls, seen by the robot's own eyes.

Beyond the paper, which needs no arm calibration near a fixation (eq. 1-2) but
follows forward kinematics wherever a hand is out of view. The robot moves one
arm at a time through seeded configurations around where it stands (joints within
``SPREAD_RAD``), fixates the hand, holds still and triangulates the hand's balls
(the wrist marker and the pose markers, ``perception.pose_markers``). A MAP least
squares (SciPy) then fits, per arm, each joint's encoder offset, the shift of each
joint's origin in its parent link and the shift of each ball on the hand, against
the balls relative to the platform; each parameter has a prior (``PRIORS``: what the
description's tolerances allow), because a ball's shift and the last links' are
hard to tell apart from the balls alone. A configuration whose balls the first fit
misses by more than ``REJECT_M`` (the arm pressed against something) is left out of a
second. Only the robot boundary is used: arm and head velocities out, encoders and
stereo frames in. The result is applied by :class:`~dualservo.model.NominalModel`
(``arm_calibration`` in the settings).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from dualservo.calibration.collect import move_arm, move_head, still_view
from dualservo.control.settings import ForceSettings
from dualservo.errors import DualservoError
from dualservo.estimation.settings import EstimationSettings
from dualservo.gaze.ik import FixationIK
from dualservo.model.calibration import ArmCalibration, ArmKinematics
from dualservo.model.nominal import NominalModel
from dualservo.objects import ObjectCatalog
from dualservo.perception.head_eye import HeadEyeModel
from dualservo.perception.perceiver import Perception
from dualservo.perception.settings import PerceptionSettings
from dualservo.robot.backend import RobotBackend
from dualservo.robot.profile import SIDES, Side

SPREAD_RAD = 0.35  # how far each arm joint moves from where it stands [rad]
MARGIN_RAD = 0.1  # and never nearer its limits than this [rad]
NOISE_M = 1e-3  # a triangulated ball's error per axis [m] (arm's length, one still frame pair)
# [rad], [m], [m] per axis: what the arm's tolerances allow. These are the simulator's default gap (its draws'
# standard deviations); a robot takes them from its datasheet, and under a larger gap they hold the fit back.
# the wrist sensor's own: the hand's weight, relative to the description's, and the sensor's bias per axis [N]
PRIORS = {"joint": np.radians(1.0), "link": 3e-3, "ball": 1e-3, "weight": 0.3, "bias": 5.0}
FORCE_NOISE_N = 0.05  # a still wrist sensor's mean force, per axis [N] (0.2 N a reading over 0.3 s of readings)
REJECT_M = 5e-3  # a configuration whose balls the fit misses by more is out of the model [m]
# the balls found as the estimator finds a hand never fixed: the wrist marker within this of where the description
# puts it [m], the other balls within this of where the description's pattern puts them from the marker seen [m]
FIND_M, PATTERN_M = EstimationSettings().first_fix_radius, EstimationSettings().pose_marker_radius


@dataclass(frozen=True, slots=True)
class BallView:
    """One still configuration: the encoder readings and the hand's balls relative to the platform."""

    q: np.ndarray  # (nq,) [rad, m]
    balls: np.ndarray  # (k, 3) wrist marker first, then the pose markers, in the platform (base) frame [m]
    force: np.ndarray | None = None  # (3,) the wrist sensor's mean force, its axes [N]: the hand's weight


class ArmModelFit:
    """Forward kinematics of one arm's balls and TCP with the calibration's parameters (a flat vector)."""

    def __init__(self, nominal: NominalModel, side: Side) -> None:
        if nominal.arm_calibration is not None:  # the parameters are the description's corrections
            raise DualservoError("calibrate the arms on the description's model, not on a calibrated one")
        profile = nominal.profile
        arm = profile.arms[side]
        self.side, self.arm = side, arm
        self.model = nominal.model.copy()
        self.data = self.model.createData()
        self.columns = profile.index(arm.joints)
        self.joints = [self.model.getJointId(j) for j in arm.joints]
        self.placements = [pin.SE3(self.model.jointPlacements[j]) for j in self.joints]
        self.balls = [nominal.frame_id(f) for f in arm.marker_frames]
        self.ball_parents = [self.model.frames[f].parentJoint for f in self.balls]
        self.ball_local = [self.model.frames[f].placement.translation.copy() for f in self.balls]
        self.tcp = nominal.frame_id(arm.tcp_frame)
        self.base = nominal.frame_id(profile.base_frame)
        self.sensor = nominal.frame_id(arm.ft_frame)
        self.weight = _weight_below(self.model, self.sensor)  # the description's hand, below the wrist sensor [N]
        n, k = len(self.joints), len(self.balls)
        self.sigma = np.r_[np.full(n, PRIORS["joint"]), np.full(3 * n, PRIORS["link"]), np.full(3 * k, PRIORS["ball"]),
                           max(PRIORS["weight"] * self.weight, 1.0), np.full(3, PRIORS["bias"])]

    def _parts(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n, k = len(self.joints), len(self.balls)
        return x[:n], x[n : 4 * n].reshape(n, 3), x[4 * n : 4 * n + 3 * k].reshape(k, 3)

    def predict(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(balls (k, 3), TCP (3,)) relative to the platform for encoder readings ``q``."""
        self._forward(x, q)
        return self._balls(x), self.data.oMf[self.base].actInv(self.data.oMf[self.tcp]).translation.copy()

    def force(self, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(3,) what the wrist sensor reads, held still at ``q``: the hand's weight in its axes, and its bias [N]."""
        self._forward(x, q)
        return self._force(x)

    def _forward(self, x: np.ndarray, q: np.ndarray) -> None:
        offsets, shifts, _ = self._parts(x)
        for placement, joint, shift in zip(self.placements, self.joints, shifts, strict=True):
            self.model.jointPlacements[joint] = pin.SE3(placement.rotation, placement.translation + shift)
        moved = np.array(q, dtype=float)
        moved[self.columns] += offsets
        pin.forwardKinematics(self.model, self.data, moved)
        pin.updateFramePlacements(self.model, self.data)

    def _balls(self, x: np.ndarray) -> np.ndarray:
        base = self.data.oMf[self.base]
        return np.array([base.actInv(self.data.oMi[parent]).act(local + shift)
                         for parent, local, shift in zip(self.ball_parents, self.ball_local, self._parts(x)[2],
                                                         strict=True)])

    def _force(self, x: np.ndarray) -> np.ndarray:
        up = self.data.oMf[self.sensor].rotation[2]  # the world's z in the sensor's axes (the platform is level)
        return up * (self.weight + x[-4]) + x[-3:]

    def miss(self, x: np.ndarray, view: BallView) -> float:
        """[m] the farthest a seen ball lies from where the parameters put it."""
        return float(np.linalg.norm(self.predict(x, view.q)[0] - view.balls, axis=1).max())

    def _residuals(self, x: np.ndarray, views: list[BallView]) -> np.ndarray:
        rows = []
        for view in views:
            self._forward(x, view.q)
            rows.append(((self._balls(x) - view.balls) / NOISE_M).ravel())
            if view.force is not None:
                rows.append((self._force(x) - view.force) / FORCE_NOISE_N)
        return np.concatenate([*rows, x / self.sigma])

    def fit(self, views: list[BallView]) -> tuple[np.ndarray, list[BallView]]:
        """(the parameters, the views they explain): fitted, then refitted (plain MAP least squares) on the views
        it misses by at most ``REJECT_M``. The first fit is robust (a Cauchy loss past ``REJECT_M`` per coordinate,
        the priors' residuals included): a few views far out of the model, an arm pressed against something, would
        otherwise pull it away from all the others."""
        x = least_squares(self._residuals, np.zeros(self.sigma.size), args=(views,), x_scale=self.sigma,
                          loss="cauchy", f_scale=REJECT_M / NOISE_M).x
        kept = [v for v in views if self.miss(x, v) <= REJECT_M]
        return least_squares(self._residuals, x, args=(kept,), x_scale=self.sigma).x, kept

    def kinematics(self, x: np.ndarray, views: list[BallView]) -> ArmKinematics:
        """The file's form of ``x``, with the balls' RMS over ``views`` before and after."""
        offsets, shifts, balls = self._parts(x)

        def rms(params: np.ndarray) -> float:
            errors = np.concatenate([self.predict(params, v.q)[0] - v.balls for v in views])
            return round(float(np.sqrt(np.mean(np.sum(errors**2, axis=1)))) * 1e3, 3)

        def mm(v: np.ndarray) -> tuple[float, float, float]:
            return (round(float(v[0]) * 1e3, 4), round(float(v[1]) * 1e3, 4), round(float(v[2]) * 1e3, 4))

        return ArmKinematics({j: round(float(np.degrees(d)), 5) for j, d in zip(self.arm.joints, offsets, strict=True)},
                             {j: mm(s) for j, s in zip(self.arm.joints, shifts, strict=True)},
                             {f: mm(s) for f, s in zip(self.arm.marker_frames, balls, strict=True)},
                             len(views), rms(x), rms(np.zeros_like(x)))


def _weight_below(model: pin.Model, frame: int) -> float:
    """[N] the weight of what the description hangs below ``frame``: its joint's subtree (the hand, its fingers)."""
    data = model.createData()
    pin.computeSubtreeMasses(model, data)
    return float(data.mass[model.frames[frame].parentJoint] * np.linalg.norm(model.gravity.linear))


def fit_arms(nominal: NominalModel, views: dict[Side, list[BallView]], touched: dict[Side, int] | None = None,
             ) -> ArmCalibration:
    """The calibration from each arm's views (an arm with none keeps the description's kinematics); ``touched``:
    how many configurations of each arm were left out because the hand met something (for the refusals)."""
    arms = {}
    for side in SIDES:
        if not views.get(side):
            arms[side] = ArmKinematics()
            continue
        fit = ArmModelFit(nominal, side)
        needed = int(np.ceil(fit.sigma.size / (3 * len(fit.balls))))
        why = f" ({touched[side]} more left out: the hand met something on the way; room to move, away from the " \
            "counter, helps)" if touched and touched.get(side) else ""
        if len(views[side]) < needed:
            raise DualservoError(f"{side} arm: {len(views[side])} configurations seen; a calibration needs "
                                 f"at least {needed}{why}")
        x, kept = fit.fit(views[side])
        if len(kept) < needed:  # the model does not explain this arm within its priors: no calibration
            raise DualservoError(f"{side} arm: only {len(kept)} of {len(views[side])} configurations fit the arm's "
                                 f"model within {REJECT_M * 1e3:.0f} mm (at least {needed} needed); its errors may "
                                 f"be larger than the priors allow{why}")
        arms[side] = fit.kinematics(x, kept)
    return ArmCalibration(nominal.profile.name, arms["left"], arms["right"])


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
