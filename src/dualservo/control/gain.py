"""Gain schedules: how fast a servo closes an error (the k of eq. 5, shaped so speeds stay bounded)."""

from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True, slots=True)
class GainSchedule:
    """Proportional gain near the target, a speed cap far from it (like ViSP's ``vpAdaptiveGain``)."""

    gain: float  # [1/s] slope at zero error
    limit: float  # [m/s] or [rad/s] the speed approached for large errors

    def __post_init__(self) -> None:
        if self.gain <= 0 or self.limit <= 0:
            raise ValueError("a gain schedule needs a positive gain and limit")

    def __call__(self, error: np.ndarray) -> np.ndarray:
        """The velocity that closes ``error``."""
        return smooth_saturate(error, self.gain, self.limit)
