"""Allocation of detected markers to hands (paper IV-B).

Every hand's marker is predicted from its kinematics at capture time and its
last offset (eq. 2 applied to the marker). A detected marker within the
allocation radius of a prediction goes to the nearest hand; a hand takes at
most one marker, the nearest; everything else is rejected. The radius may
differ per hand (a hand never seen is predicted less well).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dualservo.robot.profile import Side


@dataclass(frozen=True, slots=True)
class Allocation:
    assigned: dict[Side, int]  # hand -> index of the detected marker
    rejected: tuple[int, ...]  # detections that belong to no hand
    distances: dict[Side, float]  # [m] from prediction to the assigned marker


def allocate(detections: Sequence[np.ndarray], predicted: Mapping[Side, np.ndarray],
             radius: float | Mapping[Side, float]) -> Allocation:
    """Nearest-hand allocation of marker positions (W) within ``radius`` (per hand, or one for all) of the
    predictions."""
    radii = radius if isinstance(radius, Mapping) else {side: radius for side in predicted}
    options = []
    for k, position in enumerate(detections):
        distances = {side: float(np.linalg.norm(position - p)) for side, p in predicted.items()}
        side = min(distances, key=lambda s: distances[s])
        if distances[side] <= radii[side]:
            options.append((distances[side], k, side))
    assigned: dict[Side, int] = {}
    chosen: dict[Side, float] = {}
    for distance, k, side in sorted(options):
        if side not in assigned:
            assigned[side] = k
            chosen[side] = distance
    rejected = tuple(k for k in range(len(detections)) if k not in assigned.values())
    return Allocation(assigned, rejected, chosen)
