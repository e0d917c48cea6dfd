"""A small closed loop for tests: perceive delivered frames, gate, estimate, steer the gaze and the hands."""

from __future__ import annotations

import numpy as np

from dualservo.estimation import StateEstimator
from dualservo.gaze import FixationIK, HeadVelocityController, UpdateGate
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeModel, Percept, Perception
from dualservo.robot import Command, RobotProfile, Side
from dualservo.sim import SimBackend


def _command(profile: RobotProfile, arms: dict[Side, np.ndarray] | None = None,
             head: np.ndarray | None = None) -> Command:
    zero = Command.zero(profile)
    return Command(arms=arms or zero.arms, head=zero.head if head is None else head, hip=zero.hip,
                   platform_twist=zero.platform_twist, hands=zero.hands)


class Rig:
    """Perception, estimation and gaze wired round a simulated robot, without a task."""

    def __init__(self, backend: SimBackend, nominal: NominalModel) -> None:
        self.backend = backend
        self.nominal = nominal
        self.profile = backend.profile
        s = backend.settings
        head_eye = HeadEyeModel(nominal)
        self.perception = Perception(nominal, s.perception, s.objects, head_eye)
        self.estimator = StateEstimator(nominal, s.estimation, ["wok", "cup", "carton"])
        self.ik = FixationIK(nominal, head_eye, s.gaze.eye_margin_deg)
        self.head = HeadVelocityController(self.profile, s.gaze.gain)
        self.gate = UpdateGate(s.gaze.update_speed_limit, s.gaze.settle_s)
        self.fixation: np.ndarray | None = None
        self._last_frame = -1
        self.updates: list[tuple[float, frozenset[Side]]] = []
        self.percept: Percept | None = None  # of the last frame perceived

    def look_at(self, point: np.ndarray) -> None:
        self.fixation = self.ik.solve(self.backend.read().q, point).q

    def tick(self, arm_velocities: dict[Side, np.ndarray] | None = None) -> None:
        reading = self.backend.read()
        self.estimator.readings.add(reading.time, reading.q)
        frame = reading.stereo
        if frame is not None and frame.sequence != self._last_frame:
            self._last_frame = frame.sequence
            if self.gate.allows(frame.capture_time):  # at the capture's configuration, as the controller has it
                frame = frame.with_readings(self.estimator.readings.at(frame.capture_time, frame.q_capture))
                percept = self.percept = self.perception.perceive(frame)
                update = self.estimator.visual_update(percept, self.nominal.state(frame.q_capture))
                self.updates.append((frame.capture_time, update.hands_fixed))
        head = self.head.command(reading.q, self.fixation) if self.fixation is not None else None
        command = _command(self.profile, arm_velocities, head)
        gaze_joints = self.profile.index(self.profile.head.gaze_joints)
        velocities = np.zeros(self.profile.nq)
        velocities[self.profile.index(self.profile.head.joints)] = command.head
        self.gate.record(reading.time, velocities[gaze_joints])
        self.backend.send(command)
        self.backend.step()

    def next_percept(self) -> Percept:
        """Tick, the hands still, until a frame is perceived (the gaze gate let it through); its percept."""
        perceived = len(self.updates)
        while len(self.updates) == perceived:
            self.tick()
        assert self.percept is not None
        return self.percept

    def run(self, seconds: float, arm_velocities: dict[Side, np.ndarray] | None = None) -> None:
        for _ in range(int(round(seconds / self.backend.control_period))):
            self.tick(arm_velocities)

    def move_tcp(self, side: Side, displacement: np.ndarray, speed: float = 0.05) -> None:
        """Move one TCP by ``displacement`` (W) at ``speed``, by the nominal Jacobian, orientation held."""
        arm = self.profile.arms[side]
        columns = self.profile.index(arm.joints)
        state = self.nominal.state()
        steps = int(np.linalg.norm(displacement) / speed / self.backend.control_period)
        twist = np.r_[displacement / (steps * self.backend.control_period), 0, 0, 0]
        for _ in range(steps):
            state.update(self.backend.read().q)
            J = state.jacobian(arm.tcp_frame, columns)
            self.tick({side: np.linalg.lstsq(J, twist, rcond=None)[0],
                       ("right" if side == "left" else "left"): np.zeros(len(columns))})


