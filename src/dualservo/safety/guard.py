"""The last guard before a command leaves: joint limits with a margin, speed limits, a slower robot on a late tick.

Like ros2_control's joint limiters, and MoveIt Servo's slow-down near limits:
a joint may approach its margin only as fast as it would reach it in
``limit_horizon_s`` (so it slows down before, and never goes beyond), and a
group whose fastest joint is over its speed limit is scaled down as a whole,
keeping its direction. The servo laws already respect both; this guard makes
it true of every command, the gaze's, the hip's and any future task's alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualservo.robot.profile import SIDES, RobotProfile
from dualservo.robot.types import Command, freeze
from dualservo.safety.settings import SafetySettings


@dataclass(slots=True)
class GuardReport:
    """What the guard had to change, over a run."""

    ticks_limited: int = 0  # ticks in which some velocity was reduced
    max_speed_ratio: float = 0.0  # the largest |qd| / speed limit asked for, before the guard
    max_limit_reduction: float = 0.0  # [rad/s] the most a joint's velocity was cut for its position limit


class CommandGuard:
    def __init__(self, profile: RobotProfile, lower: np.ndarray, upper: np.ndarray,
                 settings: SafetySettings) -> None:
        self.profile = profile
        margin = math.radians(settings.limit_margin_deg)
        self.horizon = settings.limit_horizon_s
        joints = (*(profile.arms[side].joints for side in SIDES), profile.head.joints, profile.hip.joints)
        speeds = (*(profile.arm_max_velocity(side) for side in SIDES), profile.head_max_velocity,
                  profile.hip_max_velocity)
        sizes = [len(j) for j in joints]
        self._index = np.concatenate([profile.index(j) for j in joints])  # (k,) arms, head, hip
        begins = np.cumsum([0, *sizes[:-1]])
        self._starts = begins[[n > 0 for n in sizes]]  # where each group with joints begins in that order
        self._group = np.repeat(np.arange(self._starts.size), [n for n in sizes if n])  # (k,) each joint's group
        self._splits = np.cumsum(sizes)[:-1]
        self._per_speed = 1.0 / np.concatenate([np.asarray(v, dtype=float) for v in speeds])  # (k,) [s/rad]
        self._low, self._high = lower[self._index] + margin, upper[self._index] - margin
        self.max_twist = np.asarray(profile.platform.max_twist, dtype=float)
        self.report = GuardReport()
        self.sent = np.zeros(self._index.size)  # the velocities that left last, in the order of ``_index``
        accelerations = [np.radians(profile.arms[side].max_acceleration_deg) for side in SIDES]
        per_joint = np.concatenate([np.full(sizes[k], a if a > 0 else np.inf) for k, a in enumerate(accelerations)]
                                   + [np.full(sum(sizes[2:]), np.inf)])
        self._acceleration = per_joint if np.isfinite(per_joint).any() else None  # (k,) [rad/s^2]
        rate = profile.platform.max_twist_rate
        self._twist_rate = rate if np.isfinite(rate).any() else None  # (3,)
        self.sent_twist = np.zeros(3)

    def apply(self, command: Command, q: np.ndarray, slow: float = 1.0, period: float | None = None) -> Command:
        """``command`` within the limits at the encoder readings ``q``; ``slow`` (0..1] scales every motion.

        With arms' acceleration limits (profile) and the control ``period`` [s], a group's velocities change
        from the last sent by at most that much per tick, keeping their direction. The velocities that leave
        are kept in :attr:`sent` (arms, head, hip: the guard's joint order)."""
        asked = np.concatenate((command.arms["left"], command.arms["right"], command.head, command.hip))
        qd = self._accelerate(asked, period) if self._acceleration is not None and period else asked
        ratio = np.abs(qd) * self._per_speed  # of each joint's speed limit
        top = float(ratio.max())
        report = self.report
        asked_top = top if qd is asked else float((np.abs(asked) * self._per_speed).max())
        if asked_top > report.max_speed_ratio:
            report.max_speed_ratio = asked_top
        # where each joint would be after the horizon: inside its margins (nearly every tick), or moving back
        # towards them (the bounds below never stop a joint that returns from beyond a margin)
        q = q.take(self._index)
        ahead = q + qd * self.horizon
        twist = command.platform_twist
        if self._twist_rate is not None:
            if period:
                step = self._twist_rate * period
                ramped = self.sent_twist + np.clip(twist - self.sent_twist, -step, step)
                twist = twist if np.array_equal(ramped, twist) else ramped
            self.sent_twist = np.clip(twist * slow, -self.max_twist, self.max_twist)
        unchanged = qd is asked and twist is command.platform_twist  # (the acceleration limits left them)
        if unchanged and slow == 1.0 and top <= 1.0 \
                and float(((ahead - self._low) * (self._high - ahead)).min()) >= 0.0 \
                and bool((np.abs(twist) <= self.max_twist).all()):
            self.sent = qd
            return command  # nothing to change
        low = np.minimum((self._low - q) / self.horizon, 0.0)
        high = np.maximum((self._high - q) / self.horizon, 0.0)
        if unchanged and slow == 1.0 and top <= 1.0 and bool(np.all((qd >= low) & (qd <= high))) \
                and bool(np.all(np.abs(twist) <= self.max_twist)):
            self.sent = qd
            return command  # beyond a margin, but going back: nothing to change
        group = np.maximum.reduceat(ratio, self._starts)  # per group, of its fastest joint
        scale = np.where(group * slow > 1.0, slow / np.maximum(group, 1e-300), slow)[self._group]
        scaled = qd * scale
        bounded = np.clip(scaled, low, high)
        report.max_limit_reduction = max(report.max_limit_reduction, float(np.max(np.abs(bounded - scaled))))
        report.ticks_limited += 1
        self.sent = bounded
        left, right, head, hip = (freeze(part.copy()) for part in np.split(bounded, self._splits))
        return Command(arms={"left": left, "right": right}, head=head, hip=hip,
                       platform_twist=freeze(np.clip(twist * slow, -self.max_twist, self.max_twist)),
                       hands=command.hands, frames_wanted=command.frames_wanted)

    def _accelerate(self, qd: np.ndarray, period: float) -> np.ndarray:
        """``qd`` moved from the last sent velocities by at most the acceleration limits allow in ``period``."""
        assert self._acceleration is not None
        change = qd - self.sent
        over = np.abs(change) / (self._acceleration * period)  # 0 where there is no limit
        group = np.maximum.reduceat(over, self._starts)
        if float(group.max()) <= 1.0:
            return qd
        return self.sent + change / np.maximum(group, 1.0)[self._group]
