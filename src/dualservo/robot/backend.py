"""The robot boundary: a backend gives sensor readings and takes commands.

The controller holds a :class:`RobotBackend` and nothing else of the robot.
The simulator (:class:`dualservo.sim.SimBackend`) is one implementation; a
real robot would be another with the same three methods.
"""

from __future__ import annotations

from typing import Protocol

from dualservo.robot.profile import RobotProfile
from dualservo.robot.types import Command, SensorReading


class RobotBackend(Protocol):
    """A robot as the controller sees it."""

    @property
    def profile(self) -> RobotProfile:
        """The robot's profile (joints, frames, cameras, limits)."""
        ...

    @property
    def control_period(self) -> float:
        """Seconds between control ticks [s]."""
        ...

    def read(self) -> SensorReading:
        """The sensors as of now: encoders, wrist wrenches, newest stereo frame, time."""
        ...

    def send(self, command: Command) -> None:
        """Set the command for the coming control period (held until the next send)."""
        ...

    def step(self) -> None:
        """Advance to the next control tick (a simulator integrates, a real robot waits)."""
        ...
