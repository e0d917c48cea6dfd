"""The measuring posture of teaching (paper IV-C): hold the arms, look at a point or at the hands.

The teaching session that runs it is ``dualservo.teaching``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dualservo.model import NominalModel
from dualservo.robot.profile import Side
from dualservo.tasks.base import TaskOutput, TickContext, point_area


class LookTask:
    """Hold the arms, look at a point (or at the hands' centre): the measuring posture. ``closure`` closes the
    fingers (0 open, 1 closed), to teach how an object sits in the closed hand."""

    name = "look"

    def __init__(self, objects: tuple[str, ...], profile_tcps: Mapping[Side, str], nominal: NominalModel) -> None:
        self._objects = objects
        self.point: np.ndarray | None = None
        self._tcps = profile_tcps
        self._state = nominal.state()
        self.phase = "look"
        self.closure = 0.0

    @property
    def objects(self) -> tuple[str, ...]:
        return self._objects

    def step(self, context: TickContext) -> TaskOutput:
        point = self.point
        if point is None:
            self._state.update(context.q)
            point = np.mean([self._state.T_world(frame)[:3, 3] for frame in self._tcps.values()], axis=0)
        return TaskOutput("look", gaze=point_area(point, "teach"), hands={side: self.closure for side in self._tcps},
                          force_mode="off", guided=True)
