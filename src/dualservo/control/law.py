"""The least-squares servo problem of eq. (5), built and solved apart so that a test can look at it.

    minimise |J qd - dx|^2 + lambda^2 |qd|^2   with   low <= qd <= high

solved as the damped least-squares inverse qd = J^T (J J^T + lambda^2 I)^-1 dx.
A motion beyond the joints' speed limits is scaled down as a whole (its
direction kept). A joint that would still leave its bounds is held at its
bound and the free joints re-solve what the held ones no longer do.

:func:`solve` is the readable reference. The controller runs the compiled copy
in ``control/kernel.py``; ``tests/test_control.py`` holds the two equal on random
problems, at limits and near singularities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.control.limits import scale_to_speed_limits
from dualservo.robot.types import frozen_array

RESOLVE_ROUNDS = 3  # hold-and-re-solve rounds before the velocities are simply clipped
# [rad/s] a velocity this close to a bound is inside it: scaling to a speed limit lands on it only to rounding
BOUND_TOLERANCE = 1e-12


@dataclass(frozen=True, slots=True)
class ServoProblem:
    """One step's problem: the task, its damping and the joints' velocity bounds."""

    J: np.ndarray  # (6, n) task Jacobian
    dx: np.ndarray  # (6,) wanted task velocity [m/s, rad/s]
    low: np.ndarray  # (n,) joint velocity bounds [rad/s]
    high: np.ndarray  # (n,)
    max_velocity: np.ndarray  # (n,) joint speed limits [rad/s], for scaling a motion as a whole
    damping2: float  # lambda^2 [m^2]

    def __post_init__(self) -> None:
        n = self.J.shape[1]
        object.__setattr__(self, "J", frozen_array(self.J, (6, n)))
        object.__setattr__(self, "dx", frozen_array(self.dx, (6,)))
        for name in ("low", "high", "max_velocity"):
            object.__setattr__(self, name, frozen_array(getattr(self, name), (n,)))


@dataclass(frozen=True, slots=True)
class ServoSolution:
    qd: np.ndarray  # (n,) joint velocities [rad/s]
    held: np.ndarray  # (n,) bool: joints held at a bound while the others re-solved
    limited: bool  # a bound shaped the result


def _damped_inverse(J: np.ndarray, dx: np.ndarray, damping2: float) -> np.ndarray:
    A = J @ J.T
    A[np.diag_indices(6)] += damping2
    return J.T @ np.linalg.solve(A, dx)


def _outside(qd: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    return (qd < low - BOUND_TOLERANCE) | (qd > high + BOUND_TOLERANCE)


def solve(problem: ServoProblem) -> ServoSolution:
    """The damped least-squares solution inside the bounds (see the module docstring)."""
    p = problem
    qd = scale_to_speed_limits(_damped_inverse(p.J, p.dx, p.damping2), p.max_velocity)
    held = np.zeros(qd.size, dtype=bool)
    if not np.any(_outside(qd, p.low, p.high)):
        return ServoSolution(qd, held, False)
    for _ in range(RESOLVE_ROUNDS):
        held |= _outside(qd, p.low, p.high)
        bound = np.clip(qd, p.low, p.high)
        free = ~held
        if not np.any(free):
            return ServoSolution(bound, held, True)
        remaining = p.dx - p.J[:, held] @ bound[held]
        qd = bound.copy()
        qd[free] = _damped_inverse(p.J[:, free], remaining, p.damping2)
        qd = scale_to_speed_limits(qd, p.max_velocity)
        if not np.any(_outside(qd, p.low, p.high)):
            return ServoSolution(qd, held, True)
    return ServoSolution(np.clip(qd, p.low, p.high), held, True)
