"""The robot's loop, written once: read the sensors, let the controller tick, send its command, step."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol, TypeVar

from dualservo.robot.backend import RobotBackend
from dualservo.robot.types import Command, SensorReading


class Ticked(Protocol):
    @property
    def command(self) -> Command: ...


R = TypeVar("R", bound=Ticked)


class Ticker(Protocol[R]):  # type: ignore[misc]
    def tick(self, reading: SensorReading) -> R: ...


def control_loop(backend: RobotBackend, controller: Ticker[R], until: float | None = None,
                 ticks: int | None = None) -> Iterator[tuple[SensorReading, R]]:
    """(reading, the controller's record) of each tick, after its command was sent and the robot stepped.

    Runs until the backend's clock reaches ``until`` [s], for ``ticks`` ticks, or until the caller stops.
    """
    count = 0
    while ticks is None or count < ticks:
        reading = backend.read()
        if until is not None and reading.time >= until:
            return
        record = controller.tick(reading)
        backend.send(record.command)
        backend.step()
        count += 1
        yield reading, record
