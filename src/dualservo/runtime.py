"""The controller: from sensor readings to commands, one tick at a time.

    reading ─▶ perception (new frame, gaze slow) ─▶ estimation ─▶ task ─▶ arm servos (eq. 5)
                                                                 │       + force behaviour
                                                                 ├────▶ gaze (fixation IK, velocity law)
                                                                 └────▶ platform servo (III-C)

The controller holds the robot's profile and its own nominal model; it never
sees simulator state. Its :class:`VisionMode` says which visual feedback it
uses: all of it (``servo``, the paper), or a baseline that drops a part:
``kinematic-hands`` drops the hand markers (hands from forward kinematics
only, objects perceived and tracked as usual), ``objects-once`` also stops
perceiving each object once it has been located (the open loop the paper
argues against).
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, field, replace

import numpy as np

from dualservo.control import ArmServo, ExternalForce, PlatformServo, internal_offsets, safety_response
from dualservo.errors import DualservoError, unknown_choice
from dualservo.estimation import Estimate, StateEstimator
from dualservo.gaze import AreaOfInterest, FixationIK, HeadVelocityController, UpdateGate
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeModel, Percept, Perception
from dualservo.perception.table import TableEdgeDetector, TableEstimate
from dualservo.robot.profile import SIDES, Side
from dualservo.robot.types import Command, SensorReading, StereoFrame
from dualservo.settings import Settings
from dualservo.tasks.base import Task, TaskOutput, TickContext


@dataclass(frozen=True, slots=True)
class VisionMode:
    """Which visual feedback the controller uses."""

    name: str
    hand_fixes: bool  # hand markers correct the hands' kinematic estimates (eq. 1-2)
    objects_tracked: bool  # objects are perceived all along, not only until first located
    summary: str


VISION_MODES: dict[str, VisionMode] = {mode.name: mode for mode in (
    VisionMode("servo", True, True, "visual servoing: hands and objects from vision (the paper)"),
    VisionMode("kinematic-hands", False, True, "hands from forward kinematics only, objects tracked by vision"),
    VisionMode("objects-once", False, False, "objects located once, then kinematics only (open loop)"),
)}


def vision_mode(name: str) -> VisionMode:
    if name not in VISION_MODES:
        raise DualservoError(unknown_choice("mode", name, VISION_MODES))
    return VISION_MODES[name]


@dataclass(frozen=True, slots=True)
class TickRecord:
    """What happened in one tick, for plots, metrics and tests."""

    time: float
    phase: str
    output: TaskOutput
    command: Command
    position_error: dict[Side, float] = field(default_factory=dict)  # [m] servo error per hand
    error_vector: dict[Side, np.ndarray] = field(default_factory=dict)  # (3,) target - estimate [m]
    fixed: frozenset[Side] = frozenset()  # hands that got a visual fix this tick
    percept: Percept | None = None  # the frame perceived this tick, if any
    estimate: Estimate | None = None  # the fused hands and objects the task saw
    gated: bool = False  # a new frame was dropped by the gaze gate
    forces: dict[Side, np.ndarray] = field(default_factory=dict)
    platform_distance: np.ndarray | None = None  # (3,) x, y [m], yaw [rad] still to go
    seconds: float = 0.0  # wall time of the tick without perception [s]


class Controller:
    def __init__(self, nominal: NominalModel, settings: Settings, task: Task, head_eye: HeadEyeModel | None = None,
                 mode: str = "servo") -> None:
        self.nominal = nominal
        self.profile = nominal.profile
        self.settings = settings
        self.task = task
        self.mode = vision_mode(mode)
        self.head_eye = head_eye if head_eye is not None else HeadEyeModel(nominal)
        self.perception = Perception(nominal, settings.perception, settings.objects, self.head_eye)
        self.table_detector = TableEdgeDetector(settings.perception)
        self.estimator = StateEstimator(nominal, settings.estimation, task.objects)
        self.ik = FixationIK(nominal, self.head_eye, settings.gaze.eye_margin_deg)
        self.head = HeadVelocityController(self.profile, settings.gaze.gain)
        self.gate = UpdateGate(settings.gaze.update_speed_limit, settings.gaze.settle_s)
        self.servos = {side: ArmServo(nominal, side, settings.control.arm) for side in SIDES}
        self.forces = {side: ExternalForce(settings.control.force) for side in SIDES}
        self.platform = PlatformServo(settings.control.platform, self.profile.platform.max_twist)
        self._state = nominal.state()
        self._last_sequence = -1
        self._fixation_q: np.ndarray | None = None
        self._fixation_key: tuple[np.ndarray, np.ndarray] | None = None  # (point, platform pose) it was solved for
        self._located: set[str] = set()
        self.table: TableEstimate | None = None
        self._gaze = self.profile.index([self.profile.head.neck_pitch, self.profile.head.neck_yaw,
                                         self.profile.head.eye_tilt, self.profile.head.eye_pan_left,
                                         self.profile.head.eye_pan_right])
        self._platform = self.profile.index(self.profile.platform.joints)
        self._head = self.profile.index(self.profile.head.joints)
        self._last_output: TaskOutput | None = None
        self._hip_still = np.zeros(len(self.profile.hip.joints))
        self._hold: dict[Side, np.ndarray | None] = {side: None for side in SIDES}  # pose a hand without a task keeps
        self.perceived_frames = 0
        self.stereo_mismatch_frames = 0  # frames with a marker pair that failed only the epipolar check

    # --- one tick ---------------------------------------------------------------------------

    def tick(self, reading: SensorReading) -> TickRecord:
        q = np.asarray(reading.q)
        now = reading.time
        percept, fixed, gated = self._perceive(reading)
        start = wallclock.perf_counter()
        self._state.update(q)
        estimate = self.estimator.estimate(q, now)
        forces = self._forces(reading)
        gaze_arrived = self._gaze_arrived(q, now)
        context = TickContext(now, q, estimate, forces, gaze_arrived, self.table)
        output = self.task.step(context)
        self._last_output = output
        for side in output.tare:
            self.forces[side].tare(self._R_sensor(side), reading.wrenches[side].force)
        arms, errors = self._arms(q, output, estimate.hands, forces)
        head = self._gaze_command(q, output.gaze)
        twist, platform_distance = self._platform_twist(q, output.platform_target)
        limit = self.settings.control.force.safety_threshold
        if output.force_mode == "safety" and max(float(np.linalg.norm(f)) for f in forces.values()) > limit:
            twist = np.zeros(3)  # a hand meets something: the platform stops until it is clear again
        command = Command(arms=arms, head=head, hip=self._hip_still, platform_twist=twist, hands=output.hands)
        gaze_velocity = np.zeros(self.profile.nq)
        gaze_velocity[self._head] = head
        self.gate.record(now, np.r_[gaze_velocity[self._gaze], twist[2]])
        return TickRecord(now, output.phase, output, command, {s: float(np.linalg.norm(e)) for s, e in errors.items()},
                          errors, fixed, percept, estimate, gated, forces, platform_distance,
                          wallclock.perf_counter() - start)

    # --- parts ------------------------------------------------------------------------------

    def _perceive(self, reading: SensorReading) -> tuple[Percept | None, frozenset[Side], bool]:
        frame = reading.stereo
        if frame is None or frame.sequence == self._last_sequence:
            return None, frozenset(), False
        self._last_sequence = frame.sequence
        if not self.gate.allows(frame.capture_time):
            return None, frozenset(), True
        wanted = [name for name in self.task.objects if self.mode.objects_tracked or name not in self._located]
        priors = self.estimator.object_poses(frame.capture_time)
        percept = self.perception.perceive(frame, objects=wanted, priors=priors)
        self.perceived_frames += 1
        self.stereo_mismatch_frames += percept.unmatched_epipolar_px is not None
        if not self.mode.hand_fixes:
            percept = replace(percept, markers=())
        update = self.estimator.visual_update(percept, frame.q_capture)
        self._located |= set(update.objects_used)
        if self._last_output is not None and self._last_output.wants_table and percept.stereo is not None:
            self._update_table(frame, percept)
        return percept, update.hands_fixed, False

    def _update_table(self, frame: StereoFrame, percept: Percept) -> None:
        """The counter's edge, cast onto the height of the objects standing on it."""
        assert percept.stereo is not None
        heights = [T[2, 3] for T in self.estimator.object_poses(frame.capture_time).values()]
        if not heights:
            return
        edge = self.table_detector.detect(frame, percept.stereo, float(np.median(heights)))
        if edge is not None:
            self.table = edge

    def _R_sensor(self, side: Side) -> np.ndarray:
        return self._state.T_world(self.profile.arms[side].ft_frame)[:3, :3]

    def _forces(self, reading: SensorReading) -> dict[Side, np.ndarray]:
        return {side: self.forces[side].update(reading.time, self._R_sensor(side),
                                               np.asarray(reading.wrenches[side].force)) for side in SIDES}

    def _arms(self, q: np.ndarray, output: TaskOutput, hands: dict, forces: dict[Side, np.ndarray],
              ) -> tuple[dict[Side, np.ndarray], dict[Side, np.ndarray]]:
        """Joint velocities of both arms, and each servoed hand's error vector (target - estimate) [m]."""
        settings = self.settings.control.force
        offsets = {side: np.zeros(3) for side in SIDES}
        velocities = {side: output.feedforward.get(side, np.zeros(3)) for side in SIDES}
        weights = {side: 1.0 for side in SIDES}
        if output.force_mode == "safety":
            for side in SIDES:
                response = safety_response(forces[side], settings)
                velocities[side] = velocities[side] + response.velocity
                weights[side] = response.task_weight
        elif output.force_mode == "internal":
            left, right, _ = internal_offsets(forces["left"], forces["right"], hands["left"].position,
                                              hands["right"].position, settings)
            offsets = {"left": left, "right": right}
        arms, errors = {}, {}
        for side in SIDES:
            target = output.arm_targets.get(side)
            if output.guided:  # a person moves the arm; it stays where they leave it
                self._hold[side] = None
                arms[side] = np.zeros(len(self.profile.arms[side].joints))
                continue
            if target is None:  # no task for this hand: it holds where it is, and still gives way to a push
                frame = self.profile.arms[side].tcp_frame
                if self._hold[side] is None:
                    self._hold[side] = self._state.T_world(frame)
                hold = self._hold[side]
                assert hold is not None
                arms[side] = self.servos[side].step(self._state, hold, self._state.T_world(frame), velocities[side],
                                                    weights[side]).qd
                continue
            self._hold[side] = None
            adjusted = np.array(target)
            adjusted[:3, 3] += offsets[side]
            step = self.servos[side].step(self._state, adjusted, hands[side].T_world_tcp, velocities[side],
                                          weights[side])
            arms[side] = step.qd
            errors[side] = target[:3, 3] - hands[side].position
        return arms, errors

    def _gaze_arrived(self, q: np.ndarray, now: float) -> bool:
        if self._fixation_q is None:
            return False
        close = np.max(np.abs(self._fixation_q[self._gaze] - q[self._gaze])) < np.radians(
            self.settings.gaze.arrive_tolerance_deg)
        return bool(close and self.gate.max_speed(now - self.settings.gaze.settle_s, now)
                    <= self.settings.gaze.update_speed_limit)

    def _gaze_command(self, q: np.ndarray, area: AreaOfInterest | None) -> np.ndarray:
        if area is None:
            return np.zeros(len(self.profile.head.joints))
        point = np.asarray(area.point)
        pose = q[self._platform]
        key = self._fixation_key
        stale = key is None or np.linalg.norm(point - key[0]) > 0.015 or np.linalg.norm(pose[:2] - key[1][:2]) > 0.015 \
            or abs(pose[2] - key[1][2]) > np.radians(0.5)
        if stale:
            self._fixation_q = self.ik.solve(q, point).q
            self._fixation_key = (point.copy(), pose.copy())
        assert self._fixation_q is not None
        return self.head.command(q, self._fixation_q)

    def _platform_twist(self, q: np.ndarray, target: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """The platform's twist, and how far it still has to go (x, y [m], yaw [rad])."""
        if target is None:
            return np.zeros(3), None
        step = self.platform.step(q[self._platform], target)
        return step.twist, step.distance
