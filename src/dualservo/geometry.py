"""Small pose helpers shared by evaluation, reports and tools (SI units)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def pose_distance(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position [m], rotation angle [rad]) between two (4, 4) poses."""
    position = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    rotation = float(Rotation.from_matrix(T_a[:3, :3].T @ T_b[:3, :3]).magnitude())
    return position, rotation
