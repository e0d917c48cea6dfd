"""Finding the objects of a task by sweeping the gaze over the workspace, the robot standing still.

The platform approach (``tasks/approach.py``) searches the same way before it
drives; a task that starts where it will work (the pour) only looks.
"""

from __future__ import annotations

import numpy as np

from dualservo.gaze import GazeSearch
from dualservo.tasks.base import TaskOutput, TickContext, point_area


class FindObjects:
    """Phases: search, done. Done once every object has been seen within ``fresh_s``."""

    def __init__(self, objects: tuple[str, ...], search: GazeSearch, dwell_s: float, fresh_s: float) -> None:
        self.objects = objects
        self.search = search
        self.dwell_s = dwell_s
        self.fresh_s = fresh_s
        self.phase = "search"

    def _missing(self, context: TickContext) -> list[str]:
        seen = context.estimate.objects
        return [name for name in self.objects if name not in seen or seen[name].age > self.fresh_s]

    def step(self, context: TickContext) -> TaskOutput:
        missing = self._missing(context)
        if not missing:
            self.phase = "done"
            centre = np.mean([context.estimate.objects[n].position for n in self.objects], axis=0)
            return TaskOutput("search", gaze=point_area(centre, "objects"), done=True)
        status = self.search.status()
        if status.exhausted:
            return TaskOutput("search", failure=f"searched the workspace; not found: {', '.join(missing)}")
        assert status.point is not None
        self.search.dwell(context.gaze_arrived, context.time, self.dwell_s)
        return TaskOutput("search", gaze=point_area(status.point, "search"))
