"""The safety monitor: every tick, before any command leaves, is the robot still safe to move?

    reading ─▶ inspect: usable readings? (ReadingCheck) a late tick? (watchdog) fresh frames? (FrameStream)
                 │ no: hold still (the task waits); for too long: stop
                 ▼
            the controller's tick ─▶ forces: a push that goes on? ─▶ guard: limits (CommandGuard) ─▶ command

Three states a person can read (:class:`SafetyStatus`): *running*; *degraded*,
with what is degraded (bad readings or stale frames hold the robot still, a
late tick slows it down); *stopped*, with why. It recovers by itself from a
fault that ends before its timeout (a few dropped frames, one bad reading);
a stop is final until the controller is built anew, as on a real robot after
an emergency stop. Stopped, the arms command no motion except that a hand
pushed by a person still gives way (IV-D), and the hands keep their grip.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from dualservo.control.arms import GIVING_WAY
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.robot.types import Command, SensorReading, StereoFrame
from dualservo.safety.guard import CommandGuard
from dualservo.safety.inputs import ReadingCheck, StuckJoints
from dualservo.safety.settings import SafetySettings
from dualservo.safety.status import RUNNING, SafetyStatus, State
from dualservo.safety.stream import FrameStream

MAX_EVENTS = 50  # changes of state kept for the run's metrics


class SafetyMonitor:
    def __init__(self, profile: RobotProfile, lower: np.ndarray, upper: np.ndarray, settings: SafetySettings,
                 force_threshold: float) -> None:
        self.settings = settings
        self.profile = profile
        # the joints the controller drives with velocities, in a command's order (arms, head, hip)
        self._driven = np.concatenate([profile.index(joints) for joints in (
            profile.arms["left"].joints, profile.arms["right"].joints, profile.head.joints, profile.hip.joints)])
        self._to_servo = np.argsort(self._driven)  # a command's velocities, taken in ``servo``'s order
        servo = self._driven[self._to_servo]
        self.readings = ReadingCheck(profile, lower, upper, servo, settings)
        arms = np.concatenate([profile.index(profile.arms[side].joints) for side in SIDES])
        self._arm_joints = np.isin(servo, arms)  # (k,) of the driven joints, the arms'
        self._nothing = np.zeros(servo.size, dtype=bool)
        self.stuck = StuckJoints(servo, profile.joint_names, settings)
        self.stream = FrameStream()
        self.guard = CommandGuard(profile, lower, upper, settings)
        self.force_limit = settings.force_stop_factor * force_threshold  # [N]
        self.status: SafetyStatus = RUNNING
        self.events: list[dict[str, Any]] = []  # changes of state: time, state, reasons
        self.degraded_s = 0.0  # [s] of robot time not running
        self.held_ticks = 0
        self._onsets: dict[str, float] = {}  # fault kind -> robot time it began
        self._pushed_since: dict[Side, float | None] = {side: None for side in SIDES}
        self._period: float | None = None  # [s] the usual control period: the shortest seen
        self._slow = 1.0
        self._last_time: float | None = None
        self._stop: str | None = None
        self._reasons: list[str] = []
        self._clock: float | None = None  # [s] robot time of the last status
        self.usable = True  # this tick's readings can be used

    # --- before the tick -----------------------------------------------------------------

    def inspect(self, reading: SensorReading) -> SafetyStatus:
        """The status for this tick from its readings, the period since the last tick and the frame stream."""
        time = reading.time
        self.stream.start(time if math.isfinite(time) else 0.0)
        reasons: list[str] = []
        holding = False
        bad = self.readings.problems(reading)
        self.usable = not bad
        if math.isfinite(time) and (self._last_time is None or time > self._last_time):
            reasons += self._watchdog(time)
        if bad:
            holding = True
            reasons += bad
            self._persisting("readings", time, self.settings.input_timeout_s, "readings unusable: " + bad[0])
            self.stuck.reset()
        else:
            self._onsets.pop("readings", None)
            stuck = self.stuck.update(time, reading.q, self.readings.commanded)
            if stuck:
                self._stopping(stuck[0])
        stale = self.stream.stale_for(time) if math.isfinite(time) else 0.0
        if stale > self.settings.frame_timeout_s:
            holding = True
            reasons.append(f"no fresh stereo frame for {stale:.2f} s")
            if stale > self.settings.frame_stop_s:
                self._stopping(f"no fresh stereo frame for {self.settings.frame_stop_s:.1f} s")
        self._reasons = reasons
        status = self._settle(time, reasons, holding)
        if status.holding:
            self.held_ticks += 1
        return status

    def _watchdog(self, time: float) -> list[str]:
        """A control period longer than usual: commands slowed in proportion; far longer: stop."""
        last, self._last_time = self._last_time, time
        self._slow = 1.0
        if last is None:
            return []
        period = time - last
        if self._period is None or period < self._period:
            self._period = period
        if period > self.settings.period_stop_s:
            watchdog = self.settings.period_stop_s * 1e3
            self._stopping(f"control period of {period * 1e3:.0f} ms (watchdog: {watchdog:.0f} ms)")
        if period > self.settings.period_factor * self._period:
            self._slow = self._period / period
            return [f"control period of {period * 1e3:.0f} ms ({self._period * 1e3:.0f} ms usual): slowed down"]
        return []

    def frame(self, time: float, frame: StereoFrame | None) -> bool:
        """A new stereo frame came; ``frame``: about to be perceived, so check its images. Fresh?"""
        return self.stream.arrived(time, frame)

    # --- after the tick ------------------------------------------------------------------

    def guided(self, guided: bool) -> None:
        """Whether a person guides the arms now (zero-force teaching, IV-C): they move without commands, and a
        reading that moved them is no glitch."""
        self.readings.moved_by_hand = self._arm_joints if guided else self._nothing

    def forces(self, time: float, forces: Mapping[Side, np.ndarray], force_mode: str) -> None:
        """A push on a free hand (force mode ``safety`` or ``release``) beyond ``force_stop_factor`` x the threshold
        that lasts longer than ``force_stop_s``: the hand gave way and the push goes on; stop."""
        for side in SIDES:
            f = forces[side]
            if force_mode in GIVING_WAY and math.sqrt(f @ f) > self.force_limit:
                since = self._pushed_since[side]
                if since is None:
                    self._pushed_since[side] = time
                elif time - since > self.settings.force_stop_s:
                    self._stopping(f"{side} hand pushed with {math.sqrt(f @ f):.0f} N for "
                                   f"{self.settings.force_stop_s:.1f} s (it gave way)")
            else:
                self._pushed_since[side] = None

    def stop(self, time: float, reason: str) -> SafetyStatus:
        """Stop now (the controller found something it must not send)."""
        self._stopping(reason)
        return self._settle(time, self._reasons, True)

    def guarded(self, command: Command, q: np.ndarray) -> Command:
        """The command that may leave: within every limit at the readings ``q``, slowed after a late tick."""
        # a hold or a stop leaves at once: acceleration limits smooth motion, they do not delay a stop
        sent = self.guard.apply(command, q, self._slow, None if self.status.holding else self._period)
        self.readings.sent(self.guard.sent[self._to_servo])
        return sent

    # --- state ---------------------------------------------------------------------------

    def _persisting(self, kind: str, time: float, timeout: float, reason: str) -> None:
        onset = self._onsets.setdefault(kind, time if math.isfinite(time) else 0.0)
        if math.isfinite(time) and time - onset > timeout:
            self._stopping(f"{reason} for over {timeout:.1f} s")

    def _stopping(self, reason: str) -> None:
        if self._stop is None:
            self._stop = reason

    def _settle(self, time: float, reasons: list[str], holding: bool) -> SafetyStatus:
        """This tick's status; a change of state is kept as an event."""
        state: State
        why: tuple[str, ...]
        if self._stop is not None:
            state, why = "stopped", (self._stop,)
        elif reasons:
            state, why = "degraded", tuple(reasons)
        else:
            state, why = "running", ()
        previous = self.status
        if math.isfinite(time):
            if self._clock is not None and previous.state != "running":
                self.degraded_s += max(time - self._clock, 0.0)
            self._clock = time
        if state != previous.state and len(self.events) < MAX_EVENTS:
            self.events.append({"time_s": round(time, 3), "state": state, "reasons": list(why)})
        since = time if state != previous.state else previous.since
        holding = holding or state == "stopped"
        if (state, why, holding) != (previous.state, previous.reasons, previous.holding):
            self.status = SafetyStatus(state, why, holding, since)
        return self.status

    def summary(self) -> dict[str, Any]:
        """For a run's metrics: the final state, the changes of state, and what the guard had to do."""
        report = self.guard.report
        return {
            "state": self.status.state,
            "stop_reason": self._stop,
            "degraded_s": round(self.degraded_s, 3),
            "held_ticks": self.held_ticks,
            "frames_repeated": self.stream.repeated,
            "events": self.events,
            "guard": {"ticks_limited": report.ticks_limited, "max_speed_ratio": round(report.max_speed_ratio, 4),
                      "max_limit_reduction_deg_s": round(math.degrees(report.max_limit_reduction), 3)},
        }
