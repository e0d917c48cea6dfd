"""Coupled dual-arm manipulation of one grasped object (paper IV-E, eq. 6-7).

Once both hands hold the object, a virtual object frame is derived from the
two hand poses: origin midway between the TCPs, y along the line from the
right to the left hand, z as close to the world's vertical as that allows.
The hands' poses relative to it are kept; moving the virtual frame gives both
hands' targets (eq. 7 with the virtual frame as the object):

    T_world_tcp' = T_world_virtual' @ inv(T_tcp_virtual)

The closed chain can build up internal forces; the controller eases them
(``force_mode = "internal"``). Raising by ``height`` follows a minimum-jerk
profile, then the object is held.
"""

from __future__ import annotations

import numpy as np

from dualservo.estimation import Estimate
from dualservo.geometry import transform
from dualservo.robot.profile import SIDES, Side
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.settings import LiftSettings


def virtual_frame(p_left: np.ndarray, p_right: np.ndarray) -> np.ndarray:
    """(4, 4) the virtual object frame of two hands."""
    y = p_left - p_right
    y /= np.linalg.norm(y)
    z = np.array([0.0, 0.0, 1.0]) - y[2] * y
    z /= np.linalg.norm(z)
    return transform(np.c_[np.cross(y, z), y, z], (p_left + p_right) / 2)


def minimum_jerk(fraction: float) -> float:
    f = min(max(fraction, 0.0), 1.0)
    return f**3 * (10 - 15 * f + 6 * f * f)


class CoupledLift:
    """Phases: lift, hold, done."""

    def __init__(self, settings: LiftSettings) -> None:
        self.settings = settings
        self.phase = "lift"
        self.started: float | None = None
        self.T_world_virtual0 = np.eye(4)
        self.T_virtual_tcp: dict[Side, np.ndarray] = {}

    def _start(self, estimate: Estimate, time: float) -> None:
        hands = estimate.hands
        self.T_world_virtual0 = virtual_frame(hands["left"].position, hands["right"].position)
        inverse = np.linalg.inv(self.T_world_virtual0)
        self.T_virtual_tcp = {side: inverse @ np.array(hands[side].T_world_tcp) for side in SIDES}
        self.started = time

    def rise_speed(self, time: float) -> float:
        """d/dt of the virtual frame's height [m/s] (minimum jerk)."""
        assert self.started is not None
        f = (time - self.started) / self.settings.duration_s
        if not 0.0 < f < 1.0:
            return 0.0
        return self.settings.height * 30 * f * f * (1 - f) ** 2 / self.settings.duration_s

    def virtual(self, time: float) -> np.ndarray:
        """The virtual frame's target at ``time``."""
        assert self.started is not None
        T = self.T_world_virtual0.copy()
        T[2, 3] += self.settings.height * minimum_jerk((time - self.started) / self.settings.duration_s)
        return T

    def step(self, context: TickContext) -> TaskOutput:
        closed = {side: 1.0 for side in SIDES}
        tare: frozenset[Side] = frozenset()
        if self.started is None:
            self._start(context.estimate, context.time)
            tare = frozenset(SIDES)  # the object still rests on the table: zero the sensors with the grip
        elapsed = context.time - (self.started or context.time)
        s = self.settings
        if elapsed >= s.duration_s + s.hold_s:
            self.phase = "done"
        elif elapsed >= s.duration_s:
            self.phase = "hold"
        T_virtual = self.virtual(context.time)
        targets: dict[Side, np.ndarray | None] = {side: T_virtual @ self.T_virtual_tcp[side] for side in SIDES}
        rise = np.array([0.0, 0.0, self.rise_speed(context.time)])
        return TaskOutput(self.phase, arm_targets=targets, hands=closed, force_mode="internal", tare=tare,
                          gaze=point_area(T_virtual[:3, 3], "object"), done=self.phase == "done",
                          feedforward={side: rise for side in SIDES})
