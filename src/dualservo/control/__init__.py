"""Control: the per-arm PBVS law (eq. 5), limits, force safety and internal forces, platform servoing."""

from dualservo.control.force import ExternalForce, SafetyResponse, internal_offsets, safety_response
from dualservo.control.limits import JointLimits, saturate, smooth_saturate
from dualservo.control.pbvs import ArmServo, ServoStep
from dualservo.control.platform import PlatformServo, PlatformStep
from dualservo.control.settings import ArmServoSettings, ControlSettings, ForceSettings, PlatformServoSettings

__all__ = [
    "ArmServo",
    "ArmServoSettings",
    "ControlSettings",
    "ExternalForce",
    "ForceSettings",
    "JointLimits",
    "PlatformServo",
    "PlatformServoSettings",
    "PlatformStep",
    "ServoStep",
    "SafetyResponse",
    "internal_offsets",
    "safety_response",
    "saturate",
    "smooth_saturate",
]
