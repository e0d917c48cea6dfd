"""Hands that start low in front of the counter rise clear of it first.

The controller has no model of the counter but its perceived front edge and the objects standing on it. A hand
that starts an attempt lower than the counter's top + ``clear_height``, in front of the edge (or beneath the top,
behind it), would sweep its fingers into the edge on its straight way up to a pre-pose above the counter (the
fault suite's start near a singularity: both thumbs struck the edge, up to 57 N of contact). Such a hand first
goes out to ``clear_front`` in front of the edge at its own height, then up, its orientation kept; then on to
its pre-pose. Without the edge seen, or with ``clear_height = 0``, the hands go straight to their pre-poses.
"""

from __future__ import annotations

import numpy as np

from dualservo.perception.table import TableEstimate
from dualservo.tasks.settings import GraspSettings


def clearing_waypoints(T_world_tcp: np.ndarray, table: TableEstimate, on_counter: np.ndarray, top: float,
                       settings: GraspSettings) -> list[np.ndarray]:
    """(4, 4) waypoints of a hand at ``T_world_tcp`` before its pre-pose (none: it need not clear the counter);
    ``on_counter``: a point on the counter (the objects' centre), ``top``: the counter's height [m]."""
    if settings.clear_height == 0:
        return []
    T = np.array(T_world_tcp)
    p = T[:3, 3]
    front = table.in_front(p, on_counter)
    beneath = front < 0 and p[2] < top
    if not beneath and (front < 0 or p[2] >= top + settings.clear_height):
        return []  # above the counter, or high enough in front of it
    waypoints = []
    if front < settings.clear_front:  # out in front of the edge first, at the same height
        T = T.copy()
        T[:2, 3] += (settings.clear_front - front) * table.towards_front(on_counter)
        waypoints.append(T)
    T = T.copy()
    T[2, 3] = top + settings.clear_height
    waypoints.append(T)
    return waypoints
