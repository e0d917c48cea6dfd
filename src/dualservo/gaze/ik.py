"""Inverse kinematics of the head for fixation (paper IV-A).

To fixate a point, both cameras turn so that it images at their principal
points. The eyes do it alone when they can (common tilt and two pans: three
joints, four image coordinates, so vergence follows from the distance); only
if the eyes would end near a limit does the neck (pitch and yaw) join in, as
little as keeps the eyes inside their range. Neck roll and the upper head
pitch never move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.model.nominal import NominalModel
from dualservo.perception.head_eye import HeadEyeModel
from dualservo.robot.profile import SIDES

NECK_COST = 20.0  # [px/rad] turning the neck is allowed, but costs
LIMIT_COST = 5000.0  # [px/rad] an eye inside its limit margin costs far more


@dataclass(frozen=True, slots=True)
class Fixation:
    q: np.ndarray  # (nq,) the joint vector with the head turned to fixate
    residual_px: float  # largest distance of the point from an image centre
    uses_neck: bool


class FixationIK:
    """Fixation configurations on the controller's head-eye model."""

    def __init__(self, nominal: NominalModel, head_eye: HeadEyeModel, eye_margin_deg: float = 3.0) -> None:
        self.nominal = nominal
        self.head_eye = head_eye
        profile = nominal.profile
        head = profile.head
        self.eyes = profile.index([head.eye_tilt, head.eye_pan_left, head.eye_pan_right])
        self.neck = profile.index([head.neck_pitch, head.neck_yaw])
        self.margin = np.radians(eye_margin_deg)
        self._state = nominal.state()

    def _image_error(self, q: np.ndarray, target: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        self._state.update(q)
        out = []
        for k, side in enumerate(SIDES):
            camera = self.head_eye.camera(self._state, side)
            out.append(camera.project(target)[0] - camera.K[:2, 2] - offsets[k])
        return np.concatenate(out)

    def _residuals(self, q: np.ndarray, target: np.ndarray, offsets: np.ndarray, neck0: np.ndarray | None,
                   ) -> np.ndarray:
        """Image errors [px]; with the neck free, also its motion (cheap) and eye limit violations (dear)."""
        e = self._image_error(q, target, offsets)
        if neck0 is None:
            return e
        lower, upper = self.nominal.lower[self.eyes] + self.margin, self.nominal.upper[self.eyes] - self.margin
        eyes = q[self.eyes]
        over = np.minimum(eyes - lower, 0.0) + np.maximum(eyes - upper, 0.0)
        return np.r_[e, NECK_COST * (q[self.neck] - neck0), LIMIT_COST * over]

    def _solve(self, q: np.ndarray, target: np.ndarray, joints: np.ndarray, offsets: np.ndarray,
               use_neck: bool, iterations: int = 30) -> np.ndarray:
        """Gauss-Newton over ``joints`` with a numerical Jacobian."""
        lower, upper = self.nominal.lower, self.nominal.upper
        q = np.array(q, dtype=float)
        neck0 = q[self.neck].copy() if use_neck else None
        for _ in range(iterations):
            r = self._residuals(q, target, offsets, neck0)
            J = np.empty((r.size, joints.size))
            for k, joint in enumerate(joints):
                dq = np.zeros_like(q)
                dq[joint] = 1e-6
                J[:, k] = (self._residuals(q + dq, target, offsets, neck0) - r) / 1e-6
            step = np.linalg.lstsq(J, -r, rcond=None)[0]
            q[joints] += np.clip(step, -0.3, 0.3)
            q = np.clip(q, lower, upper)
            if np.max(np.abs(step)) < 1e-5:  # 0.0006 deg: far below a pixel
                break
        return q

    def solve(self, q: np.ndarray, target_world: np.ndarray, offsets_px: np.ndarray | None = None,
              allow_neck: bool = True) -> Fixation:
        """Eyes first; the neck only if the eyes alone would end near a limit or miss the point.

        ``offsets_px`` (2, 2) asks for the point that many pixels off each image centre.
        """
        offsets = np.zeros((2, 2)) if offsets_px is None else np.asarray(offsets_px)
        target = np.asarray(target_world, dtype=float)
        eyes_only = self._solve(q, target, self.eyes, offsets, use_neck=False)
        residual = float(np.max(np.abs(self._image_error(eyes_only, target, offsets))))
        lower, upper = self.nominal.lower[self.eyes], self.nominal.upper[self.eyes]
        eyes = eyes_only[self.eyes]
        inside = bool(np.all(eyes > lower + self.margin) and np.all(eyes < upper - self.margin))
        if (inside and residual < 0.5) or not allow_neck:
            return Fixation(eyes_only, residual, False)
        joints = np.concatenate([self.neck, self.eyes])
        with_neck = self._solve(q, target, joints, offsets, use_neck=True)
        with_neck = self._solve(with_neck, target, self.eyes, offsets, use_neck=False)  # exact on the eyes
        residual = float(np.max(np.abs(self._image_error(with_neck, target, offsets))))
        return Fixation(with_neck, residual, True)
