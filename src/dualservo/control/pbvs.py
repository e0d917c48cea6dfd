"""Position-based visual servoing of one arm (paper III-B, IV-D, eq. 5).

    qd = k * J+(q) * dx

dx is the 6-D error between the hand's target and its current pose: the
position part from the visual estimate (eq. 1-2), the orientation part from
forward kinematics, which vision does not measure. J is the nominal Jacobian
of the TCP for the arm's joints, in world axes. J+ is a damped least-squares
inverse whose damping grows near singularities. The gain is scheduled
(``smooth_saturate``): proportional near the target, capped at the Cartesian
speed limits far from it, so the error falls without overshoot. Joint speed
limits scale the motion as a whole; joints near a position limit are held at
the velocity that stops them at their margin and the rest re-solve the task.

Each step is one Pinocchio call (forward kinematics and the Jacobian of one
frame) and a 6x6 Cholesky solve: a few microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import pinocchio as pin

from dualservo.control.limits import JointLimits
from dualservo.control.settings import ArmServoSettings
from dualservo.model.nominal import NominalModel
from dualservo.robot.profile import Side


@dataclass(frozen=True, slots=True)
class ServoStep:
    """One step of the law, with its diagnostics."""

    qd: np.ndarray  # (n,) joint velocities of the arm [rad/s]
    position_error: float  # [m] |p_target - p_estimate|
    rotation_error: float  # [rad]
    damping: float  # [m] the least-squares damping used
    limited: bool  # a joint limit shaped the step


def _scaled(error: np.ndarray, gain: float, limit: float, out: np.ndarray, row: int) -> float:
    """Write the scheduled velocity for ``error`` into ``out[row:row + 3, 0]``; return |error|.

    Same law as :func:`dualservo.control.limits.smooth_saturate`, in scalar maths.
    """
    x, y, z = float(error[0]), float(error[1]), float(error[2])
    norm = math.sqrt(x * x + y * y + z * z)
    factor = limit * math.tanh(gain * norm / limit) / norm if norm > 1e-12 else 0.0
    out[row, 0], out[row + 1, 0], out[row + 2, 0] = x * factor, y * factor, z * factor
    return norm


class ArmServo:
    """Eq. (5) for one arm, on the controller's nominal model."""

    RECHECK_EVERY = 5  # steps between singular-value checks (they cost as much as the rest of a step)

    def __init__(self, nominal: NominalModel, side: Side, settings: ArmServoSettings) -> None:
        profile = nominal.profile
        arm = profile.arms[side]
        self.side = side
        self.settings = settings
        self.model = nominal.model
        self.data = self.model.createData()
        self.frame = nominal.frame_id(arm.tcp_frame)
        columns = profile.index(arm.joints)
        self.columns = columns
        contiguous = bool(np.all(np.diff(columns) == 1))
        self._slice = slice(int(columns[0]), int(columns[-1]) + 1) if contiguous else columns
        self.limits = JointLimits(nominal.lower[columns], nominal.upper[columns], profile.arm_max_velocity(side),
                                  np.radians(settings.limit_margin_deg), settings.limit_horizon_s)
        self._damping2 = settings.damping**2
        self._steps = 0
        self._dx = np.empty((6, 1))
        self._damping_matrix = np.eye(6) * self._damping2
        # The limits as Python floats: the per-joint checks run faster on them than numpy on 7 numbers.
        self._lower = self.limits.lower.tolist()
        self._upper = self.limits.upper.tolist()
        self._max_velocity = self.limits.max_velocity.tolist()

    def _update_damping(self, JJt: np.ndarray) -> None:
        s = self.settings
        sigma_min = float(np.sqrt(max(cv2.eigen(JJt)[1][-1, 0], 0.0)))
        if sigma_min >= s.singular_threshold:
            self._damping2 = s.damping**2
        else:
            ratio = 1.0 - (sigma_min / s.singular_threshold) ** 2
            self._damping2 = s.damping**2 + ratio * (s.singular_damping**2 - s.damping**2)
        self._damping_matrix = np.eye(6) * self._damping2

    def step(self, q: np.ndarray, T_world_target: np.ndarray, p_world_tcp: np.ndarray,
             feedforward: np.ndarray | None = None, task_weight: float = 1.0) -> ServoStep:
        """Joint velocities that move the TCP estimated at ``p_world_tcp`` towards ``T_world_target``.

        ``feedforward`` (3,) is a velocity [m/s] added to the law's: the target's own motion, so a
        moving target is tracked without lag, or a force response. ``task_weight`` scales the pull
        towards the target (force safety lowers it while the hand gives way).

        Written for speed (this runs for each arm every control tick): scalar maths in
        Python floats, numpy only where a matrix is involved.
        """
        s = self.settings
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)[:, self._slice]
        R = self.data.oMf[self.frame].rotation
        e_position = T_world_target[:3, 3] - p_world_tcp
        e_rotation = pin.log3(T_world_target[:3, :3] @ R.T)
        dx = self._dx
        position_error = _scaled(e_position, s.gain, s.max_speed, dx, 0)
        rotation_error = _scaled(e_rotation, s.gain, s.max_angular_speed, dx, 3)
        if task_weight != 1.0:
            dx *= task_weight
        if feedforward is not None:
            dx[:3, 0] += feedforward
        JJt = J @ J.T
        if self._steps % self.RECHECK_EVERY == 0:
            self._update_damping(JJt)
        self._steps += 1
        JJt += self._damping_matrix
        qd = (J.T @ cv2.solve(JJt, dx, flags=cv2.DECOMP_CHOLESKY)[1])[:, 0]
        velocities = qd.tolist()
        excess = max(abs(v) / m for v, m in zip(velocities, self._max_velocity, strict=True))
        if excess > 1.0:  # joint speed limits: scale the whole motion, keep its direction
            qd = qd / excess
            velocities = qd.tolist()
        limited = False
        h = self.settings.limit_horizon_s
        for v, angle, lower, upper, m in zip(velocities, q[self._slice].tolist(), self._lower, self._upper,
                                             self._max_velocity, strict=True):
            if v < max(-m, min((lower - angle) / h, 0.0)) or v > min(m, max((upper - angle) / h, 0.0)):
                limited = True
                break
        if limited:
            low, high = self.limits.bounds(q[self._slice])
            qd = self._respect_limits(J, dx, qd, low, high)
        return ServoStep(qd, position_error, rotation_error, math.sqrt(self._damping2), limited)

    def _respect_limits(self, J: np.ndarray, dx: np.ndarray, qd: np.ndarray, low: np.ndarray,
                        high: np.ndarray) -> np.ndarray:
        """Hold joints that would cross a limit at their bound; the free joints re-solve what remains."""
        fixed = np.zeros(qd.size, dtype=bool)
        for _ in range(3):
            fixed |= (qd < low) | (qd > high)
            bound = np.clip(qd, low, high)
            free = ~fixed
            if not np.any(free):
                return bound
            remaining = dx[:, 0] - J[:, fixed] @ bound[fixed]
            Jf = J[:, free]
            A = Jf @ Jf.T
            A[np.diag_indices(6)] += self._damping2
            solved = Jf.T @ cv2.solve(A, remaining.reshape(6, 1), flags=cv2.DECOMP_CHOLESKY)[1][:, 0]
            qd = bound.copy()
            qd[free] = solved
            qd = self.limits.scale(qd)
            if not (np.any(qd < low) or np.any(qd > high)):
                return qd
        return np.clip(qd, low, high)
