"""The controller: from sensor readings to commands, one tick at a time.

    reading ─▶ kinematic state (now; a new frame's capture: its readings, or a line through those round it)
           ─▶ perception (new frame, gaze slow; its percept used a few ticks later, perception/pipeline.py)
           ─▶ estimation ─▶ task ─▶ arms: force behaviour + PBVS (eq. 5)
                                    ├──▶ gaze: fixation IK, velocity law
                                    └──▶ platform servo (III-C)

The controller only wires: each policy lives in its package. It holds the robot's profile and its own nominal
model and never sees simulator state; it is built from :class:`~dualservo.controller_settings.ControllerSettings`,
which hold nothing of the simulator. :func:`compose` is the one place where a controller and its task are put
together, sharing one head-eye model and one fixation IK.
"""

from __future__ import annotations

import dataclasses
import math
import time as wallclock
from collections.abc import Callable, Mapping

import numpy as np

from dualservo.control import GIVING_WAY, ArmsControl, PlatformServo
from dualservo.controller_settings import ControllerSettings
from dualservo.errors import CommandError, HelperStoppedError
from dualservo.estimation import VISION_MODES, ObjectEstimate, StateEstimator, VisionMode, vision_mode
from dualservo.gaze import FixationIK, GazeDirector
from dualservo.model import KinematicState, NominalModel
from dualservo.perception import HeadEyeModel, Percept, Perception, StereoHealth
from dualservo.perception.pipeline import PerceptionPipeline
from dualservo.perception.regions import Focus
from dualservo.perception.table import TableEstimate
from dualservo.records import ControllerTiming, TickRecord
from dualservo.robot.profile import SIDES, Side
from dualservo.robot.types import Command, SensorReading, StereoFrame, freeze
from dualservo.safety import SafetyMonitor, SafetyStatus
from dualservo.tasks.base import Task, TaskOutput, TickContext

__all__ = ["VISION_MODES", "Controller", "TickRecord", "VisionMode", "compose"]

_STILL = freeze(np.zeros(3))  # the platform's twist when it does not move


class Controller:
    def __init__(self, nominal: NominalModel, settings: ControllerSettings, task: Task,
                 head_eye: HeadEyeModel | None = None, mode: str = "servo", ik: FixationIK | None = None) -> None:
        self.nominal, self.profile, self.task = nominal, nominal.profile, task
        self.mode = vision_mode(mode)
        # servo-pose; otherwise the hands' orientation as the settings say ("robot": the profile's, see Perception)
        settings = settings.with_hand_orientation() if self.mode.hand_orientation else settings
        self.head_eye = head_eye if head_eye is not None else HeadEyeModel(nominal)
        self.perception = Perception(nominal, settings.perception, settings.objects, self.head_eye)
        self.estimator = StateEstimator(nominal, settings.estimation, task.objects, self.mode)
        ik = ik if ik is not None else FixationIK(nominal, self.head_eye, settings.gaze.eye_margin_deg,
                                                 settings.gaze.ik_jacobian)
        self.gaze = GazeDirector(self.profile, ik, settings.gaze)
        self.arms = ArmsControl(nominal, settings.control)
        self.platform = PlatformServo(settings.control.platform, self.profile.platform.max_twist)
        self.now, self.capture = nominal.state(), nominal.state()  # kinematics of the readings and of a capture
        self.table: TableEstimate | None = None
        self._platform = self.profile.index(self.profile.platform.joints)
        self._hip_still = freeze(np.zeros(len(self.profile.hip.joints)))
        self._wants_table = False  # the task asked for the counter's edge: find it in the next frame
        self.stereo_health = StereoHealth(settings.perception)  # do the eyes agree? (a hint when things go wrong)
        self.pipeline = PerceptionPipeline(self.perception, settings.perception.delay_ticks,
                                           settings.perception.worker, settings.perception.reply_timeout_s)
        self.timing = ControllerTiming()
        self._ticks, self._last_sequence = 0, -1  # ticks so far; the last frame looked at
        self._last_time: float | None = None  # of the last tick's readings [s]
        self._image_seconds = 0.0  # of this tick: drawing the images of a frame before perceiving it
        self._carried: dict[str, tuple[Side, np.ndarray]] = {}  # held objects: (hand, T_tcp_object), last tick
        self.safety = SafetyMonitor(self.profile, nominal.lower, nominal.upper, settings.safety,
                                    settings.control.force.safety_threshold) if settings.safety.enabled else None
        self._last_output = TaskOutput(phase="start")  # the task's last word (a tick on hold repeats it)

    def close(self) -> None:
        """Stop the perception worker."""
        self.pipeline.close()

    def tick(self, reading: SensorReading) -> TickRecord:
        began = wallclock.perf_counter()
        loop, worked = self.pipeline.loop_seconds, self.pipeline.worked
        self._image_seconds = 0.0
        record = self._tick(reading) if self.safety is None else self._safe_tick(reading, self.safety)
        self._ticks += 1
        loop = self.pipeline.loop_seconds - loop
        self.timing.perception += loop
        self.timing.perception_worker += self.pipeline.worked - worked
        self.timing.control += wallclock.perf_counter() - began - loop - self._image_seconds  # drawing is the robot's
        return record

    def _safe_tick(self, reading: SensorReading, safety: SafetyMonitor) -> TickRecord:
        """A tick under the safety monitor: readings checked first, the command guarded last (safety/)."""
        status = safety.inspect(reading)
        record = None
        if not status.holding:
            try:
                record = self._tick(reading)
            except CommandError as e:  # the laws gave something that must not leave (not finite)
                status = safety.stop(reading.time, f"command not sent: {e}")
            except HelperStoppedError as e:  # the perceiving process died or hangs: no more percepts
                status = safety.stop(reading.time, f"perception failed: {e}")
        if record is None:
            record = self._hold(reading, status)
        q = reading.q if safety.usable else safety.readings.last_q  # the last usable readings
        # completed in place: made this tick, held by no one yet (a frozen dataclass's replace() costs more)
        if q is not None:
            object.__setattr__(record, "command", safety.guarded(record.command, q))
        object.__setattr__(record, "safety", safety.status)
        return record

    def _hold(self, reading: SensorReading, status: SafetyStatus) -> TickRecord:
        """The task waits, the robot holds still, the hands keep their grip; stopped, a pushed hand gives way."""
        frame = reading.stereo
        if frame is not None and frame.sequence != self._last_sequence:  # looked at: is the stream back?
            self._last_sequence = frame.sequence
            assert self.safety is not None
            self._draw(frame)
            self.safety.frame(reading.time, frame)
        output = self._last_output
        command = Command.zero(self.profile, hands=output.hands)
        if status.stopped and self.safety is not None and self.safety.usable and output.force_mode in GIVING_WAY:
            self.now.update(reading.q)
            forces = self.arms.sense(self.now, reading.time, reading.wrenches)
            hands = {side: self.now.T_world(self.profile.arms[side].tcp_frame) for side in SIDES}
            steps = self.arms.step(self.now, {side: None for side in SIDES}, hands, forces, output.force_mode, {})
            command = dataclasses.replace(command, arms=self.arms.command(steps))
        return TickRecord(reading.time, output.phase, output, command, safety=status)

    def _tick(self, reading: SensorReading) -> TickRecord:
        self.estimator.readings.add(reading.time, reading.q)
        percept, fixed, gated = self._perceive(reading)
        start = wallclock.perf_counter()
        q, now = reading.q, reading.time
        self.now.update(q)
        estimate = self.estimator.estimate(self.now, now)
        forces = self.arms.sense(self.now, now, reading.wrenches)
        output = self.task.step(TickContext(now, q, estimate, forces, self.gaze.arrived(q, now), self.table))
        self._last_output = output
        if self.safety is not None:
            self.safety.forces(now, forces, output.force_mode)
            self.safety.guided(output.guided)
        self._wants_table = output.wants_table
        self._carried = {name: (side, output.held[side]) for side, name in output.held_objects.items()
                         if side in output.held}
        self.arms.tare(self.now, output.tare, reading.wrenches)
        hands = {side: estimate.hands[side].T_world_tcp for side in SIDES}
        steps = self.arms.step(self.now, output.arm_targets, hands, forces, output.force_mode, output.feedforward,
                               output.guided, output.held)
        head = self.gaze.command(q, output.gaze)
        twist, distance = _STILL, None
        if output.platform_target is not None:
            platform = self.platform.step(q[self._platform], output.platform_target)
            twist, distance = platform.twist, platform.distance
            if output.force_mode in GIVING_WAY and self.arms.pushed(forces):
                twist = _STILL  # a hand meets something: the platform stops until it is clear again
        self.gaze.record(now, head, float(twist[2]))
        period = now - self._last_time if self._last_time is not None and now > self._last_time else 0.0
        self._last_time = now
        command = Command(arms=self.arms.command(steps), head=head, hip=self._hip_still, platform_twist=twist,
                          hands=output.hands, frames_wanted=self.gaze.wants_frames(now + period))
        servoed = {side: hands[side] @ output.held[side] if side in output.held else hands[side] for side in SIDES}
        errors = {side: target[:3, 3] - servoed[side][:3, 3] for side, target in output.arm_targets.items()
                  if target is not None and not output.guided}
        return TickRecord(now, output.phase, output, command, {s: math.sqrt(e @ e) for s, e in errors.items()},
                          errors, fixed, percept, estimate, gated, forces, distance,
                          wallclock.perf_counter() - start, steps)

    def _perceive(self, reading: SensorReading) -> tuple[Percept | None, frozenset[Side], bool]:
        """(the percept used this tick, the hands it fixed, whether a new frame was dropped by the gaze gate).

        A new frame the gaze gate lets through is perceived at its capture's kinematics; its percept is used
        ``perception.delay_ticks`` ticks later (:class:`PerceptionPipeline`), or when the next frame comes."""
        self.pipeline.watch(self._ticks)  # a perceiving process that died is noticed even while no percept is owed
        frame = reading.stereo
        if frame is None or frame.sequence == self._last_sequence:
            frame, gated = None, False
        else:
            self._last_sequence = frame.sequence
            gated = not self.gaze.allows(frame.capture_time)
            if not gated:
                self._draw(frame)
            fresh = self.safety is None or self.safety.frame(reading.time, None if gated else frame)
            if gated or not fresh:  # turned away by the gate, or the same images again (safety/stream.py)
                frame = None
        taken: tuple[Percept | None, frozenset[Side]] = (None, frozenset())
        if self.pipeline.due(self._ticks) or (frame is not None and self.pipeline.busy):
            taken = self._use(*self.pipeline.take())
        if frame is not None:
            self._submit(frame)
            if self.pipeline.due(self._ticks):  # no delay: used in the tick that delivered it
                taken = self._use(*self.pipeline.take())
        return taken[0], taken[1], gated

    def _draw(self, frame: StereoFrame) -> None:
        """Draw the images now if the simulator defers them (the robot's time: a robot's images come drawn)."""
        waiting = wallclock.perf_counter()
        for side in SIDES:
            frame.image(side)
        self._image_seconds += wallclock.perf_counter() - waiting

    def _submit(self, frame: StereoFrame) -> None:
        estimates = self.estimator.object_estimates(frame.capture_time)
        priors = {name: np.array(e.T_world_object) for name, e in estimates.items()}
        table_height = float(np.median([T[2, 3] for T in priors.values()])) if self._wants_table and priors else None
        capture = None
        if self.perception.usable_readings(frame):  # fitted to the readings round it if capture_window_s > 0
            frame = frame.with_readings(self.estimator.readings.at(frame.capture_time, frame.q_capture))
            self.capture.update(frame.q_capture)
            capture = self.capture
        wanted = self.estimator.wanted()
        focus = self._focus(wanted, estimates) if capture is not None else None
        held = {name: np.array(self.estimator.hands[side].estimate(capture).T_world_tcp) @ T_tcp_object
                for name, (side, T_tcp_object) in self._carried.items()} if capture is not None else {}  # eq. 6
        self.pipeline.submit(self._ticks, frame, wanted, priors, capture, table_height, focus, held)

    def _use(self, percept: Percept, capture: KinematicState | None) -> tuple[Percept, frozenset[Side]]:
        """A percept's effects: the eyes' health, the counter's edge, and the visual update of the estimates."""
        self.stereo_health.add(percept)
        if percept.table is not None:
            self.table = percept.table
        if percept.stereo is None or capture is None:
            return percept, frozenset()
        return percept, self.estimator.visual_update(percept, capture, self._carried).hands_fixed

    def _focus(self, wanted: list[str], estimates: Mapping[str, ObjectEstimate]) -> Focus | None:
        """Where to look (``perception.focus``): about predicted markers and objects all seen lately; None: all."""
        settings = self.perception.settings
        if not settings.focus:
            return None
        objects = {}
        for name in wanted:
            estimate = estimates.get(name)
            if estimate is None or estimate.age > settings.focus_fresh_s:
                return None
            objects[name] = (estimate.T_world_object, settings.focus_margin_m + estimate.sigma)
        markers = tuple(hand.predicted_marker(self.capture) for hand in self.estimator.hands.values())
        allocation = self.estimator.settings
        radius = max(allocation.allocation_radius, allocation.first_fix_radius) + max(
            self.profile.arms[s].marker_radius for s in SIDES)  # a marker farther would not be taken anyway
        return Focus(markers, radius, objects)


def compose(nominal: NominalModel, settings: ControllerSettings, build_task: Callable[[FixationIK], Task],
            head_eye: HeadEyeModel | None = None, mode: str = "servo") -> Controller:
    """The composition root: a controller and its task, sharing one head-eye model and one fixation IK."""
    head_eye = head_eye if head_eye is not None else HeadEyeModel(nominal)
    ik = FixationIK(nominal, head_eye, settings.gaze.eye_margin_deg, settings.gaze.ik_jacobian)
    return Controller(nominal, settings, build_task(ik), head_eye, mode, ik)
