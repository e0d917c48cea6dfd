"""The parts a robot profile names: platform, hip, head, arms and cameras (see :mod:`dualservo.robot.profile`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualservo.config import InvalidFieldError


@dataclass(frozen=True, slots=True)
class PlatformProfile:
    joints: tuple[str, str, str]  # x, y, yaw
    max_speed: float = 0.5  # [m/s]
    max_yaw_rate_deg: float = 30.0  # [deg/s]
    radius: float = 0.3  # [m] of the circle that holds the platform's footprint (clearance from furniture)
    # [m] half length and half width of a rectangular footprint (PR2's square base); none: the circle of radius
    footprint: tuple[float, float] | None = None
    # how fast the commanded twist may change: [m/s^2] and [deg/s^2]; 0: as fast as the commands ask
    max_acceleration: float = 0.0
    max_yaw_acceleration_deg: float = 0.0

    @property
    def max_twist(self) -> np.ndarray:
        """(3,) limits of (vx [m/s], vy [m/s], wz [rad/s])."""
        return np.array([self.max_speed, self.max_speed, np.radians(self.max_yaw_rate_deg)])

    def extent(self, angle: float) -> float:
        """[m] how far the footprint reaches from the platform's centre towards a direction ``angle`` [rad] off
        its forward axis (the circle's radius, or the rectangle's support there)."""
        if self.footprint is None:
            return self.radius
        half_length, half_width = self.footprint
        return half_length * abs(math.cos(angle)) + half_width * abs(math.sin(angle))

    @property
    def max_twist_rate(self) -> np.ndarray:
        """(3,) limits of the twist's change [m/s^2, m/s^2, rad/s^2]; inf where there is none."""
        linear = self.max_acceleration if self.max_acceleration > 0 else np.inf
        yaw = np.radians(self.max_yaw_acceleration_deg) if self.max_yaw_acceleration_deg > 0 else np.inf
        return np.array([linear, linear, yaw])


@dataclass(frozen=True, slots=True)
class HipProfile:
    joints: tuple[str, ...]
    max_velocity_deg: float = 20.0  # [deg/s] of a turning joint
    max_speed: float = 0.0  # [m/s] of a sliding (prismatic) joint, such as PR2's torso lift


@dataclass(frozen=True, slots=True)
class HeadProfile:
    """The head's joints, and which of them turn the line of sight (paper IV-A), as a chain, not as roles.

    ``fixation`` are the joints that fixate a point: ARMAR-III's common eye tilt and its two eye pans, PR2's
    pan and tilt that carry both cameras. ``support`` are slower joints that join in only when the fixation
    joints would end near a limit (ARMAR-III's neck pitch and yaw); none on a pan-tilt head. The others stay
    where they are.
    """

    joints: tuple[str, ...]
    fixation: tuple[str, ...]
    max_velocity_deg: tuple[float, ...]  # [deg/s], one per joint
    support: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if len(self.max_velocity_deg) != len(self.joints):
            raise InvalidFieldError("max_velocity_deg", "needs one value per head joint")
        if not self.fixation:
            raise InvalidFieldError("fixation", "needs at least one joint")
        for name in ("fixation", "support"):
            for joint in getattr(self, name):
                if joint not in self.joints:
                    raise InvalidFieldError(name, f"joint {joint!r} is not one of the head joints")
        both = set(self.fixation) & set(self.support)
        if both:
            raise InvalidFieldError("support", f"joint {sorted(both)[0]!r} is in fixation too")

    @property
    def gaze_joints(self) -> tuple[str, ...]:
        """The joints that turn the line of sight: the support joints, then the fixation joints."""
        return (*self.support, *self.fixation)


@dataclass(frozen=True, slots=True)
class ArmProfile:
    """One arm: its 7 (or n) joints, its frames and its hand."""

    joints: tuple[str, ...]
    tcp_frame: str
    marker_frame: str
    ft_frame: str
    hand_joints: tuple[str, ...]
    hand_open_deg: tuple[float, ...]
    hand_closed_deg: tuple[float, ...]
    marker_radius: float = 0.01  # [m] of the ball on the wrist (the description's geom of the marker's name)
    max_velocity_deg: float = 60.0  # [deg/s]
    # [deg/s^2] per joint: how fast a commanded velocity may change (a heavy hand's inertia loads its wrist
    # sensor as a push would); 0: as fast as the commands ask
    max_acceleration_deg: float = 0.0
    # More balls on the hand, each of its own colour (perception.pose_markers, in this order) and of the same size,
    # so that vision measures the hand's orientation too (perception.hand_orientation = "vision"); none: the
    # orientation comes from kinematics only, as in the paper
    pose_marker_frames: tuple[str, ...] = ()
    # The hand's links on either side of what it grips, the fingers' then the thumb's (a parallel gripper: its
    # upper and lower jaw when the TCP is level); evaluation judges a grip by them
    jaw_links: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())
    # [deg] a handle that lies just above a surface is grasped with the hand pitched down by this much (about the
    # TCP's y, the handle's axis): a long wrist held level would rest its forearm on the surface's edge
    handle_pitch_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.marker_radius <= 0:
            raise ValueError("marker_radius must be positive")
        if self.max_acceleration_deg < 0:
            raise InvalidFieldError("max_acceleration_deg", "must not be negative (0: no limit)")
        if not 0 <= self.handle_pitch_deg < 90:
            raise InvalidFieldError("handle_pitch_deg", "must lie in [0, 90) (0: the hand level)")
        if len(self.pose_marker_frames) == 1:
            raise ValueError("pose_marker_frames needs at least two frames (with the marker: three points)")
        n = len(self.hand_joints)
        if len(self.hand_open_deg) != n or len(self.hand_closed_deg) != n:
            raise ValueError("hand_open_deg and hand_closed_deg need one value per hand joint")

    @property
    def marker_frames(self) -> tuple[str, ...]:
        """The wrist marker, then the pose markers."""
        return (self.marker_frame, *self.pose_marker_frames)


@dataclass(frozen=True, slots=True)
class CameraProfile:
    """One eye's camera: its frame (OpenCV axes: x right, y down, z forward) and intrinsics."""

    frame: str
    device: str  # the backend's name for the camera
    width: int
    height: int
    fx: float  # [px]
    fy: float  # [px]
    cx: float  # [px], pixel centres at integer coordinates (OpenCV)
    cy: float  # [px]

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0 or self.fx <= 0 or self.fy <= 0:
            raise ValueError("camera width, height, fx and fy must be positive")

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


__all__ = ["ArmProfile", "CameraProfile", "HeadProfile", "HipProfile", "PlatformProfile"]
