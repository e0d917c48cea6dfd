"""Control: the per-arm PBVS law (eq. 5) cut into features, gains, damping and limits; force behaviour; platform."""

from dualservo.control.arms import FORCE_MODES, GIVING_WAY, ArmsControl
from dualservo.control.damping import SingularDamping
from dualservo.control.features import Feature, FramePoseFeature, HeldObjectFeature
from dualservo.control.force import ExternalForce, SafetyResponse, internal_offsets, safety_response
from dualservo.control.gain import GainSchedule, saturate, smooth_saturate
from dualservo.control.law import ServoProblem, ServoSolution, solve
from dualservo.control.limits import JointPositionLimit, JointVelocityLimit, Limit, velocity_bounds
from dualservo.control.pbvs import ArmServo, ServoStep
from dualservo.control.platform import PlatformServo, PlatformStep
from dualservo.control.settings import ArmServoSettings, ControlSettings, ForceSettings, PlatformServoSettings

__all__ = [
    "FORCE_MODES",
    "GIVING_WAY",
    "ArmServo",
    "ArmsControl",
    "ArmServoSettings",
    "ControlSettings",
    "ExternalForce",
    "Feature",
    "ForceSettings",
    "FramePoseFeature",
    "GainSchedule",
    "HeldObjectFeature",
    "JointPositionLimit",
    "JointVelocityLimit",
    "Limit",
    "PlatformServo",
    "PlatformServoSettings",
    "PlatformStep",
    "SafetyResponse",
    "ServoProblem",
    "ServoSolution",
    "ServoStep",
    "SingularDamping",
    "internal_offsets",
    "safety_response",
    "saturate",
    "smooth_saturate",
    "solve",
    "velocity_bounds",
]
