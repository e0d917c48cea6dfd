"""Tasks run one after another: each hands over when it reports done."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from dualservo.tasks.base import Task, TaskOutput, TickContext


class Step(Protocol):
    phase: str

    def step(self, context: TickContext) -> TaskOutput: ...


class TaskSequence(Task):
    """A task made of steps; its phase is the running step's phase."""

    def __init__(self, name: str, steps: Sequence[Step], objects: tuple[str, ...]) -> None:
        self.name = name
        self.steps = list(steps)
        self._objects = objects
        self.index = 0

    @property
    def objects(self) -> tuple[str, ...]:
        return self._objects

    @property
    def back_offs(self) -> list[str]:
        """What went wrong in each attempt that ended in backing off, over the steps that keep a ``history``."""
        return [entry for step in self.steps for entry in getattr(step, "history", [])]

    def step(self, context: TickContext) -> TaskOutput:
        output = self.steps[self.index].step(context)
        if output.failure is not None:
            return output
        if output.done and self.index + 1 < len(self.steps):
            self.index += 1
            return TaskOutput(output.phase, arm_targets=output.arm_targets, gaze=output.gaze, hands=output.hands,
                              force_mode=output.force_mode, tare=output.tare)
        return output
