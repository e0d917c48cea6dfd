"""Visual servoing of the holonomic platform (paper III-C)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.control.gain import smooth_saturate
from dualservo.control.settings import PlatformServoSettings
from dualservo.geometry import wrap_angle


@dataclass(frozen=True, slots=True)
class PlatformStep:
    twist: np.ndarray  # (3,) vx, vy [m/s], wz [rad/s] in the platform frame
    distance: np.ndarray  # (3,) remaining x, y [m] (target frame) and yaw [rad]
    arrived: bool


class PlatformServo:
    """Twist from the difference between the current and the target platform pose (x, y, yaw in W)."""

    def __init__(self, settings: PlatformServoSettings, max_twist: np.ndarray) -> None:
        self.settings = settings
        self.max_twist = np.asarray(max_twist, dtype=float)

    def step(self, pose: np.ndarray, target: np.ndarray) -> PlatformStep:
        s = self.settings
        c, si = np.cos(pose[2]), np.sin(pose[2])
        d_world = target[:2] - pose[:2]
        d_platform = np.array([c * d_world[0] + si * d_world[1], -si * d_world[0] + c * d_world[1]])
        d_yaw = wrap_angle(target[2] - pose[2])
        v = smooth_saturate(d_platform, s.gain, float(self.max_twist[0]))
        w = float(smooth_saturate(np.array([d_yaw]), s.angular_gain, float(self.max_twist[2]))[0])
        ct, st = np.cos(target[2]), np.sin(target[2])
        distance = np.array([ct * d_world[0] + st * d_world[1], -st * d_world[0] + ct * d_world[1], d_yaw])
        arrived = bool(np.linalg.norm(d_world) < s.position_tolerance and abs(d_yaw) < np.radians(s.yaw_tolerance_deg))
        return PlatformStep(np.array([v[0], v[1], w]), distance, arrived)
