"""Velocity-level gaze control: the head joints move towards a fixation configuration (IV-A)."""

from __future__ import annotations

import numpy as np

from dualservo.robot.profile import RobotProfile


class HeadVelocityController:
    """A joint-space P law on the head, scaled as a whole so every joint stays within its speed limit.

    Scaling the whole vector (instead of clipping each joint) keeps the gaze
    moving along a straight line in joint space, so the two eyes arrive together.
    """

    def __init__(self, profile: RobotProfile, gain: float) -> None:
        self.index = profile.selector(profile.head.joints)
        self.limit = profile.head_max_velocity
        self.gain = gain

    def command(self, q_now: np.ndarray, q_target: np.ndarray) -> np.ndarray:
        """(n_head,) joint velocities [rad/s] towards ``q_target`` (both full joint vectors)."""
        error = q_target[self.index] - q_now[self.index]
        velocity = self.gain * error
        excess = (np.abs(velocity) / self.limit).max()
        velocity = velocity / excess if excess > 1.0 else velocity
        velocity.flags.writeable = False  # a fresh array, read-only as a command's are
        return velocity
