"""Checks of each tick's readings: can the controller use them at all?

A real encoder or wrist sensor fails by giving NaN, a jump no motor can make,
a value outside what it can measure, or a value that stops changing while the
joint is told to move. The first three make a reading unusable (the robot then
holds still, ``monitor.py``); the last means the joint or its encoder is stuck.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from dualservo.robot.profile import SIDES, RobotProfile
from dualservo.robot.types import SensorReading
from dualservo.safety.settings import SafetySettings


class ReadingCheck:
    """Problems with a reading, against the last reading that had none: a joint reads farther than
    ``encoder_jump_deg`` from where that reading and the commands sent since put its motor."""

    def __init__(self, profile: RobotProfile, lower: np.ndarray, upper: np.ndarray, servo: np.ndarray,
                 settings: SafetySettings) -> None:
        self.names = profile.joint_names
        self.servo = servo  # (k,) the joints the controller drives with velocities
        jump = math.radians(settings.encoder_jump_deg)
        self.jump = jump
        self.lower, self.upper = lower[servo] - jump, upper[servo] + jump  # beyond: no real reading
        self.wrench_range = settings.wrench_range_n
        self.last_time: float | None = None
        self.last_q: np.ndarray | None = None  # the last usable encoder readings
        self.commanded = np.zeros(servo.size)  # [rad] the travel all commands sent so far asked of the motors
        self._expected: np.ndarray | None = None  # the last usable reading less the travel commanded by then
        self._qd = np.zeros(servo.size)  # [rad/s] the velocities sent last, held until the next tick
        self._tick_time: float | None = None
        self.moved_by_hand = np.zeros(servo.size, dtype=bool)  # joints a person guides now: they move uncommanded

    def problems(self, reading: SensorReading) -> list[str]:
        """What makes this reading unusable (empty: nothing); a usable one becomes the reference."""
        found = []
        time, q = reading.time, reading.q
        if math.isfinite(time):
            if self._tick_time is not None and time > self._tick_time:
                self.commanded = self.commanded + self._qd * (time - self._tick_time)
            self._tick_time = time
            if self.last_time is not None and time <= self.last_time:
                found.append(f"clock did not advance ({time:.3f} s after {self.last_time:.3f} s)")
        else:
            found.append(f"clock reads {time}")
        qs = None
        if not math.isfinite(float(q @ q)):  # a NaN or an infinity anywhere (one dot product: cheap)
            bad = ~np.isfinite(q)
            found.append("encoder not finite: " + ", ".join(self.names[k] for k in np.flatnonzero(bad)))
        else:
            qs = q.take(self.servo)
            found += self._implausible(qs)
        for side in SIDES:
            force, torque = reading.wrenches[side].force, reading.wrenches[side].torque
            squared = float(force @ force)
            if not (math.isfinite(squared) and math.isfinite(float(torque @ torque))):
                found.append(f"{side} wrist sensor not finite")
            elif squared > self.wrench_range**2:
                found.append(f"{side} wrist sensor beyond its range ({math.sqrt(squared):.0f} N)")
        if not found and qs is not None:
            self.last_time, self.last_q = time, q
            self._expected = qs - self.commanded  # + the travel commanded from now on: where the motors will be
        return found

    def sent(self, qd: np.ndarray) -> None:
        """The velocities of the driven joints (``servo``'s order) that left in this tick's command: the motors
        follow them."""
        self._qd = qd

    def _implausible(self, qs: np.ndarray) -> list[str]:
        """Of the driven joints' readings ``qs``: beyond their limits, or far from where the motors were told to
        go since the last usable reading."""
        found = []
        if float(((qs - self.lower) * (self.upper - qs)).min()) < 0.0:  # some joint outside [lower, upper]
            found.append("encoder beyond its joint's limits: " + self._named((qs < self.lower) | (qs > self.upper)))
        if self._expected is not None:
            deviation = np.abs(qs - self._expected - self.commanded)
            if float(deviation.max()) > self.jump:
                jumped = (deviation > self.jump) & ~self.moved_by_hand
                if jumped.any():
                    found.append("encoder jumped: " + self._named(jumped))
        return found

    def _named(self, mask: np.ndarray) -> str:
        return ", ".join(self.names[self.servo[k]] for k in np.flatnonzero(mask))


SAMPLE_S = 0.05  # [s] the stuck-joint check looks at most this often


class StuckJoints:
    """Joints that do not follow their commands: over ``stuck_s`` a joint was commanded to travel at least
    ``stuck_min_deg`` and its encoder moved less than ``stuck_fraction`` of that, in that direction."""

    def __init__(self, servo: np.ndarray, names: tuple[str, ...], settings: SafetySettings) -> None:
        self.servo = servo
        self.names = names
        self.window = settings.stuck_s
        self.fraction = settings.stuck_fraction
        self.min_travel = math.radians(settings.stuck_min_deg)
        self._history: deque[tuple[float, np.ndarray, np.ndarray]] = deque()  # (time, q, commanded travel so far)

    def update(self, time: float, q: np.ndarray, commanded: np.ndarray) -> list[str]:
        """Stuck joints as of this (usable) reading; ``commanded``: the travel all commands so far asked
        (:attr:`ReadingCheck.commanded`)."""
        history = self._history
        if history and time - history[-1][0] < SAMPLE_S:
            return []  # checked at most every SAMPLE_S: detected that much later, at a tenth of the cost
        history.append((time, q[self.servo], commanded))
        while len(history) > 1 and history[1][0] <= time - self.window:
            history.popleft()
        then, q_then, commanded_then = history[0]
        if time - then < self.window - 1e-9:
            return []
        commanded = commanded - commanded_then
        moved = (q[self.servo] - q_then) * np.sign(commanded)
        stuck = (np.abs(commanded) >= self.min_travel) & (moved < self.fraction * np.abs(commanded))
        return [f"joint {self.names[self.servo[k]]} does not follow: commanded "
                f"{math.degrees(abs(commanded[k])):.1f} deg, moved {math.degrees(moved[k]):.1f} deg in "
                f"{time - then:.1f} s" for k in np.flatnonzero(stuck)]

    def reset(self) -> None:
        """Forget the window (the robot held still on unusable readings: no commands to compare)."""
        self._history.clear()
