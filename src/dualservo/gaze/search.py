"""Searching for a target that is not in view: the gaze sweeps the workspace (issue: search)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.gaze.settings import SearchArea


def search_points(area: SearchArea) -> np.ndarray:
    """(N, 3) fixation points over the search area, row by row, near rows first, alternating direction."""
    xs = np.linspace(*area.x, area.rows) if area.rows > 1 else np.array([np.mean(area.x)])
    ys = np.linspace(area.y[1], area.y[0], area.columns) if area.columns > 1 else np.array([np.mean(area.y)])
    points: list[list[float]] = []
    for k, x in enumerate(xs):
        row = ys if k % 2 == 0 else ys[::-1]
        points.extend([float(x), float(y), area.z] for y in row)
    return np.array(points)


@dataclass(frozen=True, slots=True)
class SearchStatus:
    point: np.ndarray | None  # where to look next; None once the sweep is over
    index: int  # fixation points visited so far
    total: int
    exhausted: bool  # every point was looked at and nothing found


class GazeSearch:
    """Steps through the search points, one per call to :meth:`next` (after the gaze looked there)."""

    def __init__(self, area: SearchArea) -> None:
        self.points = search_points(area)
        self.index = 0
        self._looked_since: float | None = None  # when the gaze arrived at the current point

    def status(self) -> SearchStatus:
        exhausted = self.index >= len(self.points)
        point = None if exhausted else self.points[self.index]
        return SearchStatus(point, self.index, len(self.points), exhausted)

    def restart(self) -> None:
        """Sweep again from the first point."""
        self.index = 0
        self._looked_since = None

    def dwell(self, arrived: bool, time: float, dwell_s: float) -> None:
        """Go on to the next point once the gaze has looked at this one for ``dwell_s`` (``arrived``: it is
        there and still)."""
        if not arrived:
            return
        if self._looked_since is None:
            self._looked_since = time
        elif time - self._looked_since >= dwell_s:
            self.next()
            self._looked_since = None

    def next(self) -> SearchStatus:
        self.index += 1
        return self.status()
