"""Inverse kinematics of the head for fixation (paper IV-A).

To fixate a point, both cameras turn so that it images at their principal
points. The eyes do it alone when they can (common tilt and two pans: three
joints, four image coordinates, so vergence follows from the distance); only
if the eyes would end near a limit does the neck (pitch and yaw) join in, as
little as keeps the eyes inside their range. Neck roll and the upper head
pitch never move.

The Gauss-Newton steps use the image Jacobian of the fixated point, either
analytic (ViSP's point-feature interaction matrix times each camera's velocity
from the eye link's Jacobian) or by finite differences (``jacobian``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from dualservo.gaze import kernel
from dualservo.model.nominal import NominalModel
from dualservo.perception.head_eye import HeadEyeModel
from dualservo.robot.profile import SIDES

NECK_COST = 20.0  # [px/rad] turning the neck is allowed, but costs
LIMIT_COST = 5000.0  # [px/rad] an eye inside its limit margin costs far more


@dataclass(frozen=True, slots=True)
class Fixation:
    q: np.ndarray  # (nq,) the joint vector with the head turned to fixate
    # How far the gaze misses the point: its largest distance from an image centre, where the eyes verge; where
    # they cannot (cameras fixed on one pan-tilt head), from the centre of the pair's mean image, since then the
    # point's disparity keeps it off both centres whatever the head does
    residual_px: float
    uses_neck: bool


class FixationIK:
    """Fixation configurations on the controller's head-eye model."""

    def __init__(self, nominal: NominalModel, head_eye: HeadEyeModel, eye_margin_deg: float = 3.0,
                 jacobian: str = "numeric") -> None:
        if jacobian not in ("analytic", "numeric"):
            raise ValueError(f"jacobian must be 'analytic' or 'numeric', not {jacobian!r}")
        self.nominal = nominal
        self.head_eye = head_eye
        self.jacobian = jacobian
        profile = nominal.profile
        head = profile.head
        self.eyes = profile.index(head.fixation)  # "eyes" and "neck": the fixation and the support joints
        self.neck = profile.index(head.support)
        self.margin = np.radians(eye_margin_deg)
        self._state = nominal.state()
        self._data = nominal.model.createData()
        self._links = {side: nominal.frame_id(head_eye.eyes[side].link_frame) for side in SIDES}
        self._mounting = {side: (head_eye.eyes[side].T_link_camera[:3, :3], head_eye.eyes[side].T_link_camera[:3, 3])
                          for side in SIDES}
        self._focal = {side: (head_eye.eyes[side].fx, head_eye.eyes[side].fy) for side in SIDES}
        self._cost_jacobians: dict[bytes, np.ndarray] = {}
        self.verges = self._verges()
        if jacobian == "analytic":  # the compiled kernel loaded now, not in the first control tick (Numba's cache)
            self.image_jacobian(self._state.q, self._state.T_world(self.head_eye.eyes["left"].link_frame)[:3, 3]
                                + [1.0, 0.0, 0.0], np.zeros((2, 2)), self.eyes)

    def _verges(self) -> bool:
        """Whether the fixation joints turn the cameras against each other (ARMAR-III's eye pans) or carry both
        alike (a pan-tilt head)."""
        q = self._state.q.copy()
        before = self._state.T(self.head_eye.eyes["left"].link_frame, self.head_eye.eyes["right"].link_frame)
        for joint in self.eyes:
            moved = q.copy()
            moved[joint] += 0.1
            self._state.update(moved)
            after = self._state.T(self.head_eye.eyes["left"].link_frame, self.head_eye.eyes["right"].link_frame)
            if not np.allclose(before, after, atol=1e-9):
                return True
        return False

    def _miss(self, q: np.ndarray, target: np.ndarray, offsets: np.ndarray) -> float:
        """:attr:`Fixation.residual_px` at ``q`` (analytic: of the pinhole images the steps solve for)."""
        e = self.image_jacobian(q, target, offsets, self.eyes)[0] if self.jacobian == "analytic" \
            else self._image_error(q, target, offsets)
        return float(np.max(np.abs(e if self.verges else (e[:2] + e[2:]) / 2)))

    def _image_error(self, q: np.ndarray, target: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        self._state.update(q)
        out = []
        for k, side in enumerate(SIDES):
            camera = self.head_eye.camera(self._state, side)
            out.append(camera.project(target)[0] - camera.K[:2, 2] - offsets[k])
        return np.concatenate(out)

    def image_jacobian(self, q: np.ndarray, target: np.ndarray, offsets: np.ndarray, joints: np.ndarray,
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Image errors (4,) [px] of ``target`` in both eyes and their Jacobian (4, len(joints)) [px/rad].

        A world point seen from a camera moving with (v, w), at the eye link's origin o, moves in the camera's
        frame by -R^T (w x (p - o) + v); ViSP's point feature maps that to the image.
        """
        model, data = self.nominal.model, self._data
        pin.computeJointJacobians(model, data, self.head_eye.true_angles(q))  # the head as it truly stands
        errors, rows = np.empty(4), np.empty((4, joints.size))
        for k, side in enumerate(SIDES):
            link = self._links[side]
            placement = pin.updateFramePlacement(model, data, link)
            J = pin.getFrameJacobian(model, data, link, pin.LOCAL_WORLD_ALIGNED)[:, joints]
            (R_mount, t_mount), (fx, fy) = self._mounting[side], self._focal[side]
            kernel.eye_rows(placement.rotation, placement.translation, R_mount, t_mount, J, target, fx, fy,
                            float(offsets[k, 0]), float(offsets[k, 1]), errors, rows, k)  # compiled: gaze/kernel.py
        return errors, rows

    def _linearized(self, q: np.ndarray, target: np.ndarray, offsets: np.ndarray, neck0: np.ndarray | None,
                    joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The residuals of :meth:`_residuals` and their analytic Jacobian over ``joints``."""
        e, J = self.image_jacobian(q, target, offsets, joints)
        if neck0 is None:
            return e, J
        lower, upper = self.nominal.lower[self.eyes] + self.margin, self.nominal.upper[self.eyes] - self.margin
        eyes = q[self.eyes]
        outside = (eyes < lower) | (eyes > upper)
        over = np.minimum(eyes - lower, 0.0) + np.maximum(eyes - upper, 0.0)
        n_neck = self.neck.size
        r = np.empty(4 + n_neck + eyes.size)
        r[:4], r[4 : 4 + n_neck], r[4 + n_neck :] = e, NECK_COST * (q[self.neck] - neck0), LIMIT_COST * over
        full = np.zeros((r.size, joints.size))
        full[:4] = J
        full[4:] = self._cost_rows(joints)
        full[4 + n_neck :] *= outside[:, None]
        return r, full

    def _cost_rows(self, joints: np.ndarray) -> np.ndarray:
        """d(neck cost, limit cost)/d(joints) with every eye outside its margin (rows of inside eyes: zeroed)."""
        key = joints.tobytes()
        rows = self._cost_jacobians.get(key)
        if rows is None:
            rows = np.vstack([NECK_COST * (joints[None, :] == self.neck[:, None]),
                              LIMIT_COST * (joints[None, :] == self.eyes[:, None])]).astype(float)
            self._cost_jacobians[key] = rows
        return rows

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
        """Gauss-Newton over ``joints`` (Jacobian analytic or by finite differences)."""
        lower, upper = self.nominal.lower, self.nominal.upper
        q = np.array(q, dtype=float)
        neck0 = q[self.neck].copy() if use_neck else None
        for _ in range(iterations):
            if self.jacobian == "analytic":
                r, J = self._linearized(q, target, offsets, neck0, joints)
                step = _gauss_newton_step(J, r)
            else:
                r = self._residuals(q, target, offsets, neck0)
                J = np.empty((r.size, joints.size))
                for k, joint in enumerate(joints):
                    dq = np.zeros_like(q)
                    dq[joint] = 1e-6
                    J[:, k] = (self._residuals(q + dq, target, offsets, neck0) - r) / 1e-6
                step = np.linalg.lstsq(J, -r, rcond=None)[0]
            before = q[joints]
            q[joints] += np.clip(step, -0.3, 0.3)
            q = np.clip(q, lower, upper)
            if np.max(np.abs(step)) < 1e-5:  # 0.0006 deg: far below a pixel
                break
            if self.jacobian == "analytic" and np.max(np.abs(q[joints] - before)) < 1e-5:
                break  # held at a limit: the steps go on, the joints no longer move
        return q

    def solve(self, q: np.ndarray, target_world: np.ndarray, offsets_px: np.ndarray | None = None,
              allow_neck: bool = True) -> Fixation:
        """Eyes first; the neck only if the eyes alone would end near a limit or miss the point.

        ``offsets_px`` (2, 2) asks for the point that many pixels off each image centre.
        """
        offsets = np.zeros((2, 2)) if offsets_px is None else np.asarray(offsets_px)
        target = np.array(target_world, dtype=float)  # a fresh C array: the one layout the kernel is compiled for
        eyes_only = self._solve(q, target, self.eyes, offsets, use_neck=False)
        residual = self._miss(eyes_only, target, offsets)
        lower, upper = self.nominal.lower[self.eyes], self.nominal.upper[self.eyes]
        eyes = eyes_only[self.eyes]
        inside = bool(np.all(eyes > lower + self.margin) and np.all(eyes < upper - self.margin))
        if (inside and residual < 0.5) or not allow_neck or not self.neck.size:
            return Fixation(eyes_only, residual, False)
        joints = np.concatenate([self.neck, self.eyes])
        with_neck = self._solve(q, target, joints, offsets, use_neck=True)
        with_neck = self._solve(with_neck, target, self.eyes, offsets, use_neck=False)  # exact on the eyes
        neck_residual = self._miss(with_neck, target, offsets)
        if inside and neck_residual > 0.8 * residual:  # the neck does not help: calibrated eyes that do not quite
            return Fixation(eyes_only, residual, False)  # share a vertical (one tilt for both) miss by that much
        return Fixation(with_neck, neck_residual, True)


def _gauss_newton_step(J: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The least-squares step -J^+ r, by the normal equations (J has full column rank here), else by SVD."""
    try:
        return np.linalg.solve(J.T @ J, -(J.T @ r))
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(J, -r, rcond=None)[0]
