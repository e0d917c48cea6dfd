"""Joint and Cartesian limits of the arm servo (the "limits" of the STYLE: bounds on what the law may ask)."""

from __future__ import annotations

import numpy as np


def saturate(vector: np.ndarray, limit: float) -> np.ndarray:
    """``vector`` shortened to norm ``limit`` if longer (direction kept)."""
    norm = float(np.sqrt(vector @ vector))
    return vector * (limit / norm) if norm > limit else vector


def smooth_saturate(error: np.ndarray, gain: float, limit: float) -> np.ndarray:
    """A velocity towards zero error: ``gain * error`` when small, ``limit`` in norm when large.

    v = limit * tanh(gain |e| / limit) * e / |e| is smooth and monotone, so the
    error shrinks without overshoot and the speed never jumps at a switch.
    """
    norm = float(np.sqrt(error @ error))
    if norm < 1e-12:
        return np.zeros_like(error)
    return error * (limit * np.tanh(gain * norm / limit) / norm)


class JointLimits:
    """Velocity bounds that keep every joint inside [lower + margin, upper - margin]."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, max_velocity: np.ndarray, margin: float,
                 horizon: float) -> None:
        self.lower = np.asarray(lower, dtype=float) + margin
        self.upper = np.asarray(upper, dtype=float) - margin
        self.max_velocity = np.asarray(max_velocity, dtype=float)
        self.horizon = horizon

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) joint velocity bounds at ``q``: a joint may approach its margin, never cross it."""
        low = np.maximum(-self.max_velocity, np.minimum((self.lower - q) / self.horizon, 0.0))
        high = np.minimum(self.max_velocity, np.maximum((self.upper - q) / self.horizon, 0.0))
        return low, high

    def scale(self, qd: np.ndarray) -> np.ndarray:
        """``qd`` scaled down as a whole so no joint exceeds its speed limit (the motion keeps its direction)."""
        excess = float(np.max(np.abs(qd) / self.max_velocity))
        return qd / excess if excess > 1.0 else qd
