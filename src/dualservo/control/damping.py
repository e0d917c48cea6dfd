"""Damping of the least-squares inverse, scheduled on the Jacobian's smallest singular value (eq. 5's J+)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def singular_values(J: np.ndarray) -> np.ndarray:
    """(6,) singular values of ``J``, largest first."""
    return np.linalg.svd(J, compute_uv=False)


class SingularDamping:
    """lambda grows from ``damping`` to ``singular_damping`` as sigma_min falls from ``threshold`` to 0.

    lambda^2 = d^2 + (1 - (sigma_min / threshold)^2) (d_s^2 - d^2) below the threshold, d^2 above.
    The singular values cost about as much as the rest of a servo step, and they change slowly,
    so they are measured every ``recheck_every`` steps; in between the last damping holds.
    """

    def __init__(self, damping: float, singular_damping: float, threshold: float, recheck_every: int = 5,
                 measure: Callable[[np.ndarray], np.ndarray] = singular_values) -> None:
        if min(damping, singular_damping, threshold) <= 0 or recheck_every < 1:
            raise ValueError("damping, singular damping and threshold must be positive, recheck_every >= 1")
        self.damping = damping
        self.singular_damping = singular_damping
        self.threshold = threshold
        self.recheck_every = recheck_every
        self.measure = measure  # J -> its singular values (the controller passes the compiled copy)
        self.damping2 = damping**2  # [m^2] lambda^2 in use
        self.singular_values: np.ndarray | None = None  # (6,) at the last check, largest first
        self._steps = 0

    def schedule(self, sigma_min: float) -> float:
        """lambda^2 for a smallest singular value ``sigma_min``."""
        if sigma_min >= self.threshold:
            return self.damping**2
        ratio = 1.0 - (sigma_min / self.threshold) ** 2
        return self.damping**2 + ratio * (self.singular_damping**2 - self.damping**2)

    def peek(self, J: np.ndarray) -> float:
        """lambda^2 that :meth:`update` would give for ``J``, without advancing the schedule."""
        if self._steps % self.recheck_every == 0:
            return self.schedule(float(singular_values(J)[-1]))
        return self.damping2

    def update(self, J: np.ndarray) -> float:
        """lambda^2 for this step's Jacobian ``J`` (6, n), checking its singular values when due."""
        if self._steps % self.recheck_every == 0:
            self.singular_values = self.measure(J)
            self.damping2 = self.schedule(float(self.singular_values[-1]))
        self._steps += 1
        return self.damping2
