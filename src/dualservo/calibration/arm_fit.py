"""The arms' calibration fit: each arm's kinematics, its wrist sensor's bias and its hand's weight, from still views
of the hand's balls and the wrist sensor's readings (``dualservo calibrate arms``, :mod:`dualservo.calibration.arms`).

A MAP least squares (SciPy) fits, per arm, each joint's encoder offset, the shift of each joint's origin in its
parent link, the shift of each ball on the hand, and the sensor's bias and the hand's weight; each parameter has a
prior (``PRIORS``: what the description's tolerances allow), because a ball's shift and the last links' are hard to
tell apart from the balls alone. The weight tells what the balls cannot: a turn of the balls on the hand about the
last joint's axis is to the eyes that joint's offset, but the sensor turns with the joint. A configuration whose
balls the first, robust fit misses by more than ``REJECT_M`` (the arm pressed against something) is left out of a
second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.optimize import least_squares

from dualservo.errors import DualservoError
from dualservo.model.calibration import ArmCalibration, ArmKinematics
from dualservo.model.nominal import NominalModel
from dualservo.robot.profile import SIDES, Side

NOISE_M = 1e-3  # a triangulated ball's error per axis [m] (arm's length, one still frame pair)
# [rad], [m], [m] per axis: what the arm's tolerances allow. These are the simulator's default gap (its draws'
# standard deviations); a robot takes them from its datasheet, and under a larger gap they hold the fit back.
# the wrist sensor's own: the hand's weight, relative to the description's, and the sensor's bias per axis [N]
PRIORS = {"joint": np.radians(1.0), "link": 3e-3, "ball": 1e-3, "weight": 0.3, "bias": 5.0}
FORCE_NOISE_N = 0.05  # a still wrist sensor's mean force, per axis [N] (0.2 N a reading over 0.3 s of readings)
REJECT_M = 5e-3  # a configuration whose balls the fit misses by more is out of the model [m]
REJECT_N = 0.5  # or whose wrist force (ten times the noise: something touches the hand) [N]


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

    def force_miss(self, x: np.ndarray, view: BallView) -> float:
        """[N] how far the wrist sensor's reading lies from the weight and bias the parameters give (0: none)."""
        return 0.0 if view.force is None else float(np.linalg.norm(self.force(x, view.q) - view.force))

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
        it misses by at most ``REJECT_M`` and whose wrist force by at most ``REJECT_N``. The first fit is robust (a
        Cauchy loss past five standard deviations per coordinate, the priors' residuals included): a few views far
        out of the model, an arm pressed against something, a finger resting on something lighter than the moves'
        guard feels, would otherwise pull it away from all the others. A sensor whose readings are not finite, or
        that the weight explains in fewer than half the views, is left out: the fit is then the balls' alone (one
        that reads zeros, none fitted, is a weightless hand to the fit and tells it nothing)."""
        views = [v if v.force is None or np.all(np.isfinite(v.force)) else BallView(v.q, v.balls) for v in views]
        x = least_squares(self._residuals, np.zeros(self.sigma.size), args=(views,), x_scale=self.sigma,
                          loss="cauchy", f_scale=REJECT_M / NOISE_M).x
        felt = [v for v in views if v.force is not None]
        if felt and sum(self.force_miss(x, v) <= REJECT_N for v in felt) < len(felt) / 2:
            return self.fit([BallView(v.q, v.balls) for v in views])
        kept = [v for v in views if self.miss(x, v) <= REJECT_M and self.force_miss(x, v) <= REJECT_N]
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
                                 f"model within {REJECT_M * 1e3:.0f} mm and {REJECT_N:g} N (at least {needed} "
                                 f"needed); its errors may "
                                 f"be larger than the priors allow{why}")
        arms[side] = fit.kinematics(x, kept)
    return ArmCalibration(nominal.profile.name, arms["left"], arms["right"])
