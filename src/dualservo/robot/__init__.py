"""The backend interface and the plain values that cross it."""

from dualservo.robot.backend import RobotBackend
from dualservo.robot.profile import SIDES, RobotProfile, Side, load_profile
from dualservo.robot.types import Command, SensorReading, StereoFrame, Wrench

__all__ = [
    "SIDES",
    "Command",
    "RobotBackend",
    "RobotProfile",
    "SensorReading",
    "Side",
    "StereoFrame",
    "Wrench",
    "load_profile",
]
