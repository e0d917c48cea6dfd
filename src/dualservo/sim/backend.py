"""The simulated robot behind the robot boundary.

:class:`SimBackend` gives what a real ARMAR-III gives: encoder readings,
wrist wrenches, delayed stereo frames with the encoder readings at capture,
and time; it takes joint velocities, a platform twist and hand closures.

How the true robot moves (all hidden from the controller):

* Each arm, hip and head joint has a motor whose position is the integral of
  the commanded velocity, clipped to the joint limits. The encoder reads the
  motor. The link follows through a position servo of finite stiffness, so
  under load it sags away from what the encoder says; the true angle also
  differs by a fixed offset (sim/gap.py).
* The platform integrates the commanded twist with slip; odometry integrates
  it without.
* Fingers are force-limited servos; their encoders read the link.
* Cameras capture at their own rate; each frame arrives after a latency,
  carrying the encoder readings of its capture time. A frame's images are
  drawn when first looked at (``sim.frames = "on_demand"``), from a copy of
  the scene at capture: the same pixels, and no cost for the frames that the
  controller's gaze gate turns away or that are superseded unseen. With
  ``sim.frames = "ahead"`` every pair is drawn at capture in a second process
  (``sim/ahead.py``) while physics and control go on: the same pixels again.
"""

from __future__ import annotations

import time as wallclock
import weakref
from collections import deque
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from dualservo.robot.profile import SIDES, RobotProfile, Side, load_profile
from dualservo.robot.types import Command, SensorReading, StereoFrame, Wrench
from dualservo.sim.ahead import AheadRenderer
from dualservo.sim.faults import FaultInjector
from dualservo.sim.gap import GapSample, apply_gap, draw_gap, gap_parameters
from dualservo.sim.rendering import ImageNoise, Renderer
from dualservo.sim.world import World, build_world

if TYPE_CHECKING:  # the simulator is built from the full settings (dualservo.settings holds its own)
    from dualservo.settings import Settings


@dataclass(slots=True)
class SimStats:
    """Counters for evaluation: what the robot's own limits had to catch."""

    physics_steps: int = 0
    frames_captured: int = 0
    frames_drawn: int = 0  # pairs whose images were drawn (all of them with sim.frames = "every")
    velocity_clips: int = 0  # commands beyond the velocity limits, clipped by the robot
    position_clips: int = 0  # physics steps in which a joint's motor was stopped at its limit (commanded beyond)
    render_seconds: float = 0.0  # wall time spent drawing eye images, with their noise [s]
    physics_seconds: float = 0.0  # wall time of the physics steps, without drawing [s]


@dataclass(slots=True)
class _PendingFrame:
    deliver_at: float
    frame: StereoFrame


@dataclass(slots=True)
class _Streams:
    """Independent seeded random streams, so that one does not shift another."""

    encoder: np.random.Generator
    wrench: np.random.Generator
    image: np.random.Generator

    @classmethod
    def spawn(cls, seed_sequence: np.random.SeedSequence) -> _Streams:
        encoder, wrench, image = (np.random.default_rng(s) for s in seed_sequence.spawn(3))
        return cls(encoder, wrench, image)


class SimBackend:
    """The MuJoCo humanoid in its kitchen, as a :class:`~dualservo.robot.RobotBackend`."""

    def __init__(self, settings: Settings, profile: RobotProfile | None = None) -> None:
        self.settings = settings
        self._profile = profile if profile is not None else load_profile(settings.robot)
        world_seed, gap_seed, stream_seed, fault_seed = np.random.SeedSequence(settings.seed).spawn(4)
        self.world: World = build_world(settings, self._profile, np.random.default_rng(world_seed))
        self.model = self.world.model
        parameters = gap_parameters(settings.sim.gap)
        self.gap: GapSample = draw_gap(parameters, self.model, self._profile, np.random.default_rng(gap_seed))
        apply_gap(self.gap, self.model, self._profile)
        self.data = mujoco.MjData(self.model)
        self._streams = _Streams.spawn(stream_seed)
        self._index_robot()
        self.faults = FaultInjector(settings.sim.faults, self.model, self._profile, np.random.default_rng(fault_seed))
        self.stats = SimStats()
        self._renderer: Renderer | None = None
        camera = self._profile.cameras["left"]
        self._image_shape = (camera.height, camera.width, 3)
        self._noise = ImageNoise(parameters.image_noise, self._image_shape, self._streams.image)
        self._scenes: list[mujoco.MjData] = []  # spare copies of the scene for frames drawn on demand
        self._ahead: AheadRenderer | None = None  # the drawing process (sim.frames = "ahead")
        self._scene_qpos = np.zeros(self.model.nq)  # the joint positions whose kinematics are in data now
        self.reset()

    # --- the robot boundary -------------------------------------------------------------

    @property
    def profile(self) -> RobotProfile:
        return self._profile

    @property
    def control_period(self) -> float:
        return 1.0 / self.settings.sim.control_rate_hz

    @property
    def time(self) -> float:
        return float(self.data.time)

    def read(self) -> SensorReading:
        q = self._encoders()
        if not self.faults.empty:
            q = self.faults.encoders(self.time, q)
        return SensorReading(
            time=self.time,
            q=q,
            wrenches={side: self._wrench(side) for side in SIDES},
            stereo=self._latest_frame,
        )

    @property
    def latest_frame(self) -> StereoFrame | None:
        """The newest delivered stereo frame, without taking a reading (no sensor noise is drawn).

        For observers beside the loop (videos, recordings): calling :meth:`read` would draw encoder and
        wrench noise and so change the run they watch.
        """
        return self._latest_frame

    def send(self, command: Command) -> None:
        command.check_shapes(self._profile)
        qd = np.zeros(self._profile.nq)
        for side in SIDES:
            qd[self._arm_index[side]] = command.arms[side]
        qd[self._head_index] = command.head
        qd[self._hip_index] = command.hip
        limited = np.clip(qd, -self._qd_max, self._qd_max)
        twist = np.clip(command.platform_twist, -self._profile.platform.max_twist, self._profile.platform.max_twist)
        if np.any(limited != qd) or np.any(twist != command.platform_twist):
            self.stats.velocity_clips += 1
        self._qd = limited
        self._twist = twist
        self._sent_at = self.time
        for side in SIDES:
            self._closure[side] = command.hands[side]
        self._frames_wanted = command.frames_wanted

    def step(self) -> None:
        start, drawing = wallclock.perf_counter(), self.stats.render_seconds
        ahead = self.settings.sim.frames == "ahead"
        faults = None if self.faults.empty else self.faults
        substeps = self._substeps if faults is None else self._substeps + faults.extra_substeps(self.time)
        for _ in range(substeps):
            self._drive(self.model.opt.timestep)
            if ahead:  # mj_step leaves the kinematics of the positions it began from
                self._scene_qpos[:] = self.data.qpos
            if faults is not None:
                faults.disturb(self.time, self.data)
            mujoco.mj_step(self.model, self.data)
            self.stats.physics_steps += 1
            self._cameras()
        self.stats.physics_seconds += wallclock.perf_counter() - start - (self.stats.render_seconds - drawing)

    # --- setup --------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the start: robot in its starting posture, objects in place, then settle."""
        mujoco.mj_resetData(self.model, self.data)
        profile = self._profile
        self._motor = profile.posture(self.settings.scene.robot.posture)
        for joint, angle in self.settings.scene.robot.joints_deg.items():
            self._motor[profile.index([joint])[0]] = np.radians(angle)
        self._motor = np.clip(self._motor, self._lower, self._upper)
        self._qd = np.zeros(profile.nq)
        self._twist = np.zeros(3)
        self._sent_at = 0.0  # [s] robot time of the last command
        self._closure: dict[Side, float] = {side: 0.0 for side in SIDES}
        self._frames_wanted = True
        self._odometry = np.zeros(3)
        self._platform_ref = self.world.robot_start.copy()
        self.data.qpos[self._qpos[self._servo]] = self._motor[self._servo] - self._offsets[self._servo]
        self.data.qpos[self._qpos[self._platform_index]] = self._platform_ref
        for side in SIDES:
            self.data.qpos[self._qpos[self._hand_index[side]]] = self._hand_target(side)
        mujoco.mj_forward(self.model, self.data)
        for _ in range(int(round(self.settings.sim.settle_s * self.settings.sim.physics_rate_hz))):
            self._drive(0.0)
            mujoco.mj_step(self.model, self.data)
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._scene_qpos[:] = self.data.qpos
        self._pending: deque[_PendingFrame] = deque()
        self._latest_frame: StereoFrame | None = None
        self._next_capture = 0.0
        self._sequence = 0
        self._unfrozen: StereoFrame | None = None  # the last frame captured outside a freeze_frames fault
        self._cameras()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._ahead is not None:
            self._ahead.close()
            self._ahead = None

    def __enter__(self) -> SimBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- internals ----------------------------------------------------------------------

    def _index_robot(self) -> None:
        profile, model = self._profile, self.model
        joint_ids = []
        for name in profile.joint_names:
            joint_ids.append(model.joint(name).id)
        joint_ids_arr = np.array(joint_ids)
        self._qpos = model.jnt_qposadr[joint_ids_arr]
        self._dof = model.jnt_dofadr[joint_ids_arr]
        self._lower = np.where(model.jnt_limited[joint_ids_arr] > 0, model.jnt_range[joint_ids_arr, 0], -np.inf)
        self._upper = np.where(model.jnt_limited[joint_ids_arr] > 0, model.jnt_range[joint_ids_arr, 1], np.inf)
        actuator_of_joint = {
            int(model.actuator_trnid[a, 0]): a
            for a in range(model.nu)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        }
        self._actuator = np.array([actuator_of_joint[j] for j in joint_ids])
        kp = model.actuator_gainprm[self._actuator, 0]
        kv = -model.actuator_biasprm[self._actuator, 2]
        self._feedforward = kv / kp  # [s] ctrl offset per unit velocity: kp * (kv/kp) * qd = kv * qd
        self._arm_index = {side: profile.index(profile.arms[side].joints) for side in SIDES}
        self._hand_index = {side: profile.index(profile.arms[side].hand_joints) for side in SIDES}
        self._head_index = profile.index(profile.head.joints)
        self._hip_index = profile.index(profile.hip.joints)
        self._platform_index = profile.index(profile.platform.joints)
        self._servo = np.concatenate([self._hip_index, self._head_index, *self._arm_index.values()])
        self._qd_max = np.full(profile.nq, np.inf)
        for side in SIDES:
            self._qd_max[self._arm_index[side]] = profile.arm_max_velocity(side)
        self._qd_max[self._head_index] = profile.head_max_velocity
        self._qd_max[self._hip_index] = profile.hip_max_velocity
        self._offsets = np.zeros(profile.nq)  # encoder - true angle
        for joint, offset in self.gap.joint_offsets.items():
            self._offsets[profile.index([joint])[0]] = offset
        # The drives are commanded in encoder terms; the true stops were moved by the offsets (apply_gap), so the
        # drives stop where the encoders read the description's limits.
        self._lower += self._offsets
        self._upper += self._offsets
        self._hand_open = {side: np.radians(profile.arms[side].hand_open_deg) for side in SIDES}
        self._hand_closed = {side: np.radians(profile.arms[side].hand_closed_deg) for side in SIDES}
        self._ft_sensors: dict[Side, tuple[int, int]] = {}
        for side in SIDES:
            site = model.site(profile.arms[side].ft_frame).id
            found: dict[int, int] = {}
            for s in range(model.nsensor):
                if model.sensor_objtype[s] == mujoco.mjtObj.mjOBJ_SITE and model.sensor_objid[s] == site:
                    found[int(model.sensor_type[s])] = int(model.sensor_adr[s])
            self._ft_sensors[side] = (found[mujoco.mjtSensor.mjSENS_FORCE], found[mujoco.mjtSensor.mjSENS_TORQUE])
        self._substeps = int(round(self.settings.sim.physics_rate_hz / self.settings.sim.control_rate_hz))

    def _hand_target(self, side: Side) -> np.ndarray:
        c = self._closure[side]
        return self._hand_open[side] + c * (self._hand_closed[side] - self._hand_open[side])

    def _drive(self, dt: float) -> None:
        """Integrate the held command over ``dt`` into motor and platform references (500 times a robot second:
        ufuncs and methods, not NumPy's slower wrappers such as np.clip and np.any)."""
        ctrl = self.data.ctrl
        qd, twist = self._qd, self._twist
        if self.data.time - self._sent_at > self.settings.sim.command_timeout_s + 1e-9:  # the controller fell silent
            qd, twist = np.zeros_like(qd), np.zeros(3)
        if not self.faults.empty:
            stuck = self.faults.stuck(self.time)
            if stuck.size:  # these motors do not move, whatever they are told
                qd = qd.copy()
                qd[stuck] = 0.0
        unclipped = self._motor + qd * dt
        motor = np.minimum(np.maximum(unclipped, self._lower), self._upper)
        servo = self._servo
        if (motor[servo] != unclipped[servo]).any():
            self.stats.position_clips += 1
        qd = (motor - self._motor) / dt if dt > 0 else np.zeros_like(motor)
        self._motor = motor
        ctrl[self._actuator[servo]] = motor[servo] - self._offsets[servo] + self._feedforward[servo] * qd[servo]
        # Platform: true motion slips against what odometry integrates.
        slipped = twist * (1.0 + self.gap.platform_slip)
        v_kitchen = _rotate(self._platform_ref[2], slipped)
        self._platform_ref += v_kitchen * dt
        self._odometry += _rotate(self._odometry[2], twist) * dt
        platform = self._platform_index
        ctrl[self._actuator[platform]] = self._platform_ref + self._feedforward[platform] * v_kitchen
        for side in SIDES:
            ctrl[self._actuator[self._hand_index[side]]] = self._hand_target(side)

    def _encoders(self) -> np.ndarray:
        q = np.array(self.data.qpos[self._qpos])
        q[self._servo] = self._motor[self._servo]
        q[self._platform_index] = self._odometry
        sigma = np.radians(self.gap.parameters.encoder_noise_deg)
        if sigma > 0:
            noisy = np.concatenate([self._servo, *self._hand_index.values()])
            q[noisy] += self._streams.encoder.normal(0.0, sigma, noisy.size)
        return q

    def _wrench(self, side: Side) -> Wrench:
        force_adr, torque_adr = self._ft_sensors[side]
        force = np.array(self.data.sensordata[force_adr : force_adr + 3])
        torque = np.array(self.data.sensordata[torque_adr : torque_adr + 3])
        sigma = self.gap.parameters.ft_noise_n
        if sigma > 0:
            force += self._streams.wrench.normal(0.0, sigma, 3)
            torque += self._streams.wrench.normal(0.0, sigma * 0.05, 3)
        if not self.faults.empty:
            self.faults.wrench(self.time, side, force, torque)
        return Wrench(force, torque)

    def _cameras(self) -> None:
        """Capture when a camera period has passed; deliver frames whose latency is over."""
        now = self.time
        if now + 1e-9 >= self._next_capture:
            self._capture(now)
            self._next_capture += 1.0 / self.settings.sim.camera_rate_hz
        while self._pending and self._pending[0].deliver_at <= now + 1e-9:
            self._latest_frame = self._pending.popleft().frame

    def _capture(self, now: float) -> None:
        offsets = [self._noise.draw(self._image_shape) for _ in SIDES]
        q = self._encoders()
        faults = None if self.faults.empty else self.faults
        hidden: frozenset[int] = frozenset()
        if faults is not None:
            q = faults.encoders(now, q)
            hidden = faults.hidden_geoms(now)
        if faults is not None and faults.frozen(now) and self._unfrozen is not None:
            source = self._unfrozen  # the camera sends its last buffer again, under a new time
            frame = StereoFrame.deferred(lambda: (source.left, source.right), now, q, self._sequence)
        elif self.settings.sim.frames == "every":
            frame = StereoFrame(*self._draw(self.data, offsets, hidden), now, q, self._sequence)
        elif self.settings.sim.frames == "ahead" and not hidden:
            qpos = self._scene_qpos.copy()
            if self._frames_wanted:  # the controller will look: draw it now, beside the loop
                self._drawing_process().submit(self._sequence, qpos, offsets)
                self.stats.frames_drawn += 1
            frame = StereoFrame.deferred(partial(self._images_drawn, self._sequence, qpos, offsets), now, q,
                                         self._sequence)
        else:
            scene = self._scenes.pop() if self._scenes else mujoco.MjData(self.model)
            mujoco.mj_copyData(scene, self.model, self.data)  # what the cameras see now, positions computed
            frame = StereoFrame.deferred(partial(self._draw, scene, offsets, hidden), now, q, self._sequence)
            weakref.finalize(frame, self._scenes.append, scene)  # a frame no one looked at gives its copy back
        if faults is None or not faults.frozen(now):
            self._unfrozen = frame
        self._sequence += 1
        self.stats.frames_captured += 1
        if faults is not None and faults.dropped(now):
            return  # lost on the way
        deliver = now + self.gap.parameters.camera_latency_s
        if faults is not None:
            deliver += faults.extra_latency(now)
            if self._pending:  # a stalled link holds the frames behind it
                deliver = max(deliver, self._pending[-1].deliver_at)
        self._pending.append(_PendingFrame(deliver, frame))

    def _drawing_process(self) -> AheadRenderer:
        if self._ahead is None:
            camera = self._profile.cameras["left"]
            noise = self._noise.fields
            self._ahead = AheadRenderer(self.model, (camera.device, self._profile.cameras["right"].device),
                                        camera.width, camera.height, noise, self.settings.sim.cull, self.gap.lenses)
        return self._ahead

    def _images_drawn(self, sequence: int, qpos: np.ndarray,
                      offsets: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """Frame ``sequence``'s images from the drawing process (or drawn here, the same, if drawn over)."""
        start = wallclock.perf_counter()
        images = self._drawing_process().images(sequence)
        self.stats.render_seconds += wallclock.perf_counter() - start
        if images is not None:
            for image in images:
                image.setflags(write=False)
            return images
        scene = mujoco.MjData(self.model)
        scene.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, scene)
        mujoco.mj_camlight(self.model, scene)
        return self._draw(scene, offsets)

    def _draw(self, data: mujoco.MjData, offsets: list[tuple[int, int]],
              hidden: frozenset[int] = frozenset()) -> tuple[np.ndarray, np.ndarray]:
        """Both eyes' images of the scene in ``data``, with the image noise at ``offsets``; ``hidden``: geoms not
        drawn (an injected occlusion)."""
        start = wallclock.perf_counter()
        if self._renderer is None:
            camera = self._profile.cameras["left"]
            self._renderer = Renderer(self.model, camera.width, camera.height, eyes=True,
                                      cull=self.settings.sim.cull, lenses=self.gap.lenses)
        left, right = (self._noise.apply(self._renderer.render(data, self._profile.cameras[side].device, hidden),
                                         offset)
                       for side, offset in zip(SIDES, offsets, strict=True))
        for image in (left, right):
            image.setflags(write=False)  # handed over as is: StereoFrame need not copy it
        self.stats.frames_drawn += 1
        self.stats.render_seconds += wallclock.perf_counter() - start
        return left, right


def _rotate(yaw: float, twist: np.ndarray) -> np.ndarray:
    """A planar twist in the platform frame, turned by the heading ``yaw`` into the axes it is measured in (K or W)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * twist[0] - s * twist[1], s * twist[0] + c * twist[1], twist[2]])

