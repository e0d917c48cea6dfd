"""Is a hand getting anywhere? Stall, contact and stale-object checks for a servoed hand (recovery, beyond IV-D).

The paper's robot had a person at hand when a grasp went wrong. Here each hand
on its way to a target is watched: its error must keep shrinking, it must not
keep pushing against something on the way, and the object it is heading for
must not stay unseen while the hand touches things (a pushed object is not
where its last sighting says). Any of them makes the hand *stuck*, and the grasp
backs off and looks again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.tasks.settings import RecoverySettings


@dataclass(frozen=True, slots=True)
class Stuck:
    """Why a hand is stuck, in words a user can act on."""

    reason: str
    push: np.ndarray | None = None  # (3,) [N] the external force on the hand, when it was pushed


class ProgressMonitor:
    """Watches one hand's estimated error to its target, the external force on it, and its object's age."""

    def __init__(self, settings: RecoverySettings) -> None:
        self.settings = settings
        self.reset(0.0)

    def reset(self, time: float) -> None:
        """Start watching afresh (a new target, a new attempt)."""
        self._best = math.inf
        self._improved_at = time
        self._pushing_since: float | None = None
        self._target: np.ndarray | None = None

    def update(self, time: float, error: float, target: np.ndarray, hand: np.ndarray, force: np.ndarray,
               object_age: float, free: bool = False) -> Stuck | None:
        """``error``: [m] to the target; ``target``, ``hand``: (3,) positions; ``force``: (3,) external force [N]
        on the hand; ``object_age``: [s] since the target's object was last seen; ``free``: the target is in free
        space (a pre-pose), where any touch is an obstacle (``free_contact_s``), not only a push back."""
        s = self.settings
        if self._target is not None and float(np.linalg.norm(target - self._target)) > s.target_jump:
            self.reset(time)  # the object was seen elsewhere: a new target, judged afresh
        self._target = np.array(target)
        if error < self._best - s.stall_progress:
            self._best, self._improved_at = error, time
        if time - self._improved_at > s.stall_s:
            return Stuck(f"no progress for {s.stall_s:.0f} s, {error * 1e3:.0f} mm short")
        if free:  # in free space a touch from any side is an obstacle
            against = float(np.linalg.norm(force))
        else:  # the push back along the way
            towards = target - hand
            length = float(np.linalg.norm(towards))
            against = float(-force @ towards) / length if length > 1e-6 else 0.0
        if against < s.contact_force:
            self._pushing_since = None
            return None
        if self._pushing_since is None:
            self._pushing_since = time
        pushed_for = time - self._pushing_since
        if free and pushed_for > s.free_contact_s:
            return Stuck(f"touched with {against:.1f} N for {pushed_for:.1f} s on its way to the pre-pose, "
                         f"{error * 1e3:.0f} mm short", np.array(force))
        if pushed_for > s.contact_s:
            return Stuck(f"pushed back by {against:.1f} N for {pushed_for:.1f} s, {error * 1e3:.0f} mm short",
                         np.array(force))
        if object_age > s.stale_object_s:
            return Stuck(f"touching something while its object went unseen for {object_age:.1f} s",
                         np.array(force))
        return None


def step_aside(offset: np.ndarray, stuck: Stuck, settings: RecoverySettings) -> tuple[np.ndarray, str]:
    """After a push, a hand's target offset moved along the push (away from what pushed), and a note saying so."""
    if stuck.push is None or float(np.linalg.norm(stuck.push)) < settings.sidestep_force:
        return offset, ""
    shifted = offset + settings.sidestep * stuck.push / float(np.linalg.norm(stuck.push))
    length = float(np.linalg.norm(shifted))
    if length > settings.max_sidestep:
        shifted = shifted * (settings.max_sidestep / length)
    x, y, z = shifted * 1e3
    return shifted, f" (next time {x:+.0f}, {y:+.0f}, {z:+.0f} mm aside)"


class HandClosure:
    """How far a hand's fingers have closed, from its joint readings: 0 open .. 1 fully closed. Fingers that meet
    an object stop short of closed; a hand that closes fully holds nothing."""

    def __init__(self, profile: RobotProfile) -> None:
        arms = {side: profile.arms[side] for side in SIDES}
        self._joints = {side: profile.index(arm.hand_joints) for side, arm in arms.items()}
        self._open = {side: np.radians(arm.hand_open_deg) for side, arm in arms.items()}
        self._closed = {side: np.radians(arm.hand_closed_deg) for side, arm in arms.items()}

    def __call__(self, q: np.ndarray, side: Side) -> float:
        span = self._closed[side] - self._open[side]
        return float(np.mean((q[self._joints[side]] - self._open[side]) / span))

    def empty(self, q: np.ndarray, threshold: float) -> str | None:
        """Which hands closed beyond ``threshold``, on nothing (the object was not where it was tracked)."""
        closed = {side: self(q, side) for side in self._joints}
        empty = [f"{side} ({value:.0%} closed)" for side, value in closed.items() if value > threshold]
        return f"hands closed on nothing: {', '.join(empty)}" if empty else None


class Settle:
    """Close only once the hands have settled: both at their grasp poses, then both within ``settled`` or
    held there for ``settle_s``. Without it the fingers close the moment the last hand enters the tolerance,
    so that hand closes at the tolerance's edge."""

    def __init__(self, settled: float, settle_s: float) -> None:
        self.settled = settled
        self.settle_s = settle_s
        self.since: float | None = None

    def __call__(self, time: float, ready: bool, worst_error: float) -> bool:
        if not ready:
            self.since = None
            return False
        if self.since is None:
            self.since = time
        return worst_error < self.settled or time - self.since >= self.settle_s
