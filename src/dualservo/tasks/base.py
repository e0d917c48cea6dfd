"""What a task sees each tick and what it asks for.

A task is a state machine over phases. It gets the fused estimate of hands and
objects, the external wrist forces and whether the gaze has arrived, and it
returns hand targets, a gaze request, hand closures, a platform target and
which force behaviour applies. The controller turns that into joint
velocities (``dualservo.runtime``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from dualservo.estimation import Estimate
from dualservo.gaze import AreaOfInterest
from dualservo.perception.table import TableEstimate
from dualservo.robot.profile import SIDES, Side

ForceMode = Literal["safety", "release", "internal", "off"]


@dataclass(frozen=True, slots=True)
class TickContext:
    time: float  # [s]
    q: np.ndarray  # (nq,) encoder readings
    estimate: Estimate
    forces: dict[Side, np.ndarray]  # (3,) external force on each hand, world axes [N]
    gaze_arrived: bool  # the gaze is at the requested fixation and slow
    table: TableEstimate | None = None


@dataclass(frozen=True, slots=True)
class TaskOutput:
    phase: str
    arm_targets: dict[Side, np.ndarray | None] = field(default_factory=lambda: {s: None for s in SIDES})
    gaze: AreaOfInterest | None = None
    hands: dict[Side, float] = field(default_factory=lambda: {s: 0.0 for s in SIDES})
    platform_target: np.ndarray | None = None  # (3,) x, y [m], yaw [rad] in W
    force_mode: ForceMode = "safety"
    tare: frozenset[Side] = frozenset()  # zero these wrist sensors now (nothing but the hand's own load)
    wants_table: bool = False  # perceive the counter's edge
    stages: dict[Side, str] = field(default_factory=dict)  # which taught pose each hand is heading for
    feedforward: dict[Side, np.ndarray] = field(default_factory=dict)  # moving targets: (3,) velocity [m/s] or
    # (6,) twist [m/s, rad/s] of the target frame, world axes
    # Hands that carry an object (decoupled manipulation, IV-E): T_tcp_object, the object held in the hand (eq. 6).
    # Their arm targets are then the object's desired pose (eq. 7), and the servo moves the object's frame.
    held: dict[Side, np.ndarray] = field(default_factory=dict)
    held_objects: dict[Side, str] = field(default_factory=dict)  # what those hands carry: vision checks it there
    guided: bool = False  # a person guides the arms (zero-force teaching, IV-C): command them no motion
    done: bool = False
    failure: str | None = None  # why the task gave up


class Task(Protocol):
    """What the controller runs: a state machine stepped once per tick."""

    name: str

    @property
    def objects(self) -> tuple[str, ...]:
        """The objects this task needs perceived."""
        ...

    def step(self, context: TickContext) -> TaskOutput:
        """Advance one tick."""
        ...


def point_area(point: np.ndarray, label: str) -> AreaOfInterest:
    return AreaOfInterest(np.asarray(point, dtype=float), frozenset(), label)
