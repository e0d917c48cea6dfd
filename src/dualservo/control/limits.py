"""Limits on what a servo law may ask of the joints: one family, each giving velocity bounds at q.

Like mink's ``limits/``: a limit knows its joints' bounds for the next instant;
the law intersects them (:func:`velocity_bounds`) and the solver keeps every
joint inside them (``control/law.py``).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np


class Limit(Protocol):
    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) joint velocity bounds [rad/s] at the arm's joint angles ``q``."""
        ...


class JointVelocityLimit:
    """Each joint's speed limit [rad/s]; a motion beyond it is scaled down as a whole, keeping its direction."""

    def __init__(self, max_velocity: np.ndarray) -> None:
        self.max_velocity = np.asarray(max_velocity, dtype=float)
        if np.any(self.max_velocity <= 0):
            raise ValueError("joint speed limits must be positive")

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return -self.max_velocity, self.max_velocity

    def scale(self, qd: np.ndarray) -> np.ndarray:
        """``qd`` scaled down as a whole so no joint exceeds its speed limit."""
        return scale_to_speed_limits(qd, self.max_velocity)


def scale_to_speed_limits(qd: np.ndarray, max_velocity: np.ndarray) -> np.ndarray:
    """``qd`` scaled down as a whole (direction kept) so that no |qd_k| exceeds ``max_velocity[k]``."""
    excess = float(np.max(np.abs(qd) / max_velocity))
    return qd / excess if excess > 1.0 else qd


class JointPositionLimit:
    """Keeps each joint inside [lower + margin, upper - margin]: it may reach its margin in ``horizon``, never cross."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, margin: float, horizon: float) -> None:
        if horizon <= 0 or margin < 0:
            raise ValueError("the limit horizon must be positive and the margin not negative")
        self.lower = np.asarray(lower, dtype=float) + margin  # [rad]
        self.upper = np.asarray(upper, dtype=float) - margin  # [rad]
        self.horizon = horizon  # [s]

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        low = np.minimum((self.lower - q) / self.horizon, 0.0)
        high = np.maximum((self.upper - q) / self.horizon, 0.0)
        return low, high


def velocity_bounds(limits: Iterable[Limit], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The intersection of the limits' bounds at ``q``."""
    low, high = np.full(q.shape, -np.inf), np.full(q.shape, np.inf)
    for limit in limits:
        limit_low, limit_high = limit.bounds(q)
        low, high = np.maximum(low, limit_low), np.minimum(high, limit_high)
    return low, high
