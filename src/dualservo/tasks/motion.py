"""Motions of a carried object: minimum-jerk, turning about a point of the object (the pour's carton about its
spout), with the twist the servo takes as feedforward."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.tasks.coupled import minimum_jerk


@dataclass(frozen=True, slots=True)
class Motion:
    """One object's minimum-jerk motion between two poses, turning about ``pivot`` (in the object's frame).

    The turn is the geodesic (slerp) from the start's orientation to the end's: R(s) = R0 Exp(s k) with
    k = Log(R0^T R1); the pivot goes along a straight line.
    """

    start: np.ndarray  # (4, 4)
    end: np.ndarray  # (4, 4)
    duration: float  # [s]
    pivot: np.ndarray  # (3,)
    _turn: np.ndarray = field(init=False, repr=False)  # k, in the start's frame [rad]
    _ends: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)  # the pivot at start and end, world

    def __post_init__(self) -> None:
        R0, R1 = self.start[:3, :3], self.end[:3, :3]
        object.__setattr__(self, "_turn", Rotation.from_matrix(R0.T @ R1).as_rotvec())
        object.__setattr__(self, "_ends", (R0 @ self.pivot + self.start[:3, 3], R1 @ self.pivot + self.end[:3, 3]))

    def _fraction(self, elapsed: float) -> float:
        return min(max(minimum_jerk(elapsed / self.duration), 0.0), 1.0)  # rounding can leave it a hair above 1

    def _rotation(self, s: float) -> np.ndarray:
        return np.asarray(self.start[:3, :3] @ Rotation.from_rotvec(s * self._turn).as_matrix())

    def at(self, elapsed: float) -> np.ndarray:
        s = self._fraction(elapsed)
        R = self._rotation(s)
        p0, p1 = self._ends
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = (1 - s) * p0 + s * p1 - R @ self.pivot
        return T

    def twist(self, elapsed: float) -> np.ndarray:
        """(6,) the moving frame's velocity [m/s] and angular velocity [rad/s] at ``elapsed``, world axes (the
        servo's feedforward: a turning target is followed without lag)."""
        if not 0.0 < elapsed < self.duration:
            return np.zeros(6)
        f = elapsed / self.duration
        rate = (30 * f**2 - 60 * f**3 + 30 * f**4) / self.duration  # ds/dt of the minimum-jerk profile
        R = self._rotation(self._fraction(elapsed))
        omega = self.start[:3, :3] @ self._turn * rate
        p0, p1 = self._ends
        velocity = (p1 - p0) * rate - np.cross(omega, R @ self.pivot)
        return np.r_[velocity, omega]


def shared_point(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The point of an object's frame that poses ``A`` and ``B`` put in the same place (on the axis of the turn
    between them; the one nearest the frame's origin); least squares if they share none."""
    point, *_ = np.linalg.lstsq(A[:3, :3] - B[:3, :3], B[:3, 3] - A[:3, 3], rcond=None)
    return np.asarray(point)
