"""Inverse kinematics on the nominal model by damped least squares.

Offline use only (postures, tests, teaching set-ups); the servo loop uses the
PBVS law of eq. (5) instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.geometry import pose_error
from dualservo.model.nominal import KinematicState


@dataclass(frozen=True, slots=True)
class IKResult:
    q: np.ndarray  # (nq,) solution [rad, m]
    position_error: float  # [m]
    rotation_error: float  # [rad]
    iterations: int
    converged: bool


def solve_ik(state: KinematicState, frame: str, T_world_target: np.ndarray, columns: np.ndarray,
             rotation_weight: float = 0.3, damping: float = 1e-3, iterations: int = 300,
             tolerance: float = 1e-5) -> IKResult:
    """Move ``columns`` of ``state.q`` so that ``frame`` reaches the target; ``state`` ends at the result."""
    nominal = state.nominal
    weights = np.array([1, 1, 1, rotation_weight, rotation_weight, rotation_weight])
    e = pose_error(state.T_world(frame), T_world_target)
    for k in range(iterations):
        if np.linalg.norm(e[:3]) < tolerance and np.linalg.norm(e[3:]) < tolerance * 10:
            return IKResult(state.q.copy(), float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])), k, True)
        J = state.jacobian(frame, columns) * weights[:, None]
        dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), e * weights)
        q = state.q.copy()
        q[columns] += np.clip(dq, -0.2, 0.2)
        state.update(nominal.clip(q))
        e = pose_error(state.T_world(frame), T_world_target)
    return IKResult(state.q.copy(), float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])), iterations, False)
