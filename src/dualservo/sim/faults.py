"""Faults the simulator injects, to try the controller's safety monitor (``dualservo faults``).

Each fault is a setting (``[[sim.faults]]``): a kind, a window of robot time
(``start_s``, ``duration_s``, optionally a seeded ``jitter_s`` on the start, and
``after``: a task phase the window is timed from), a target (a joint, a hand
side, an object, ``platform``) and a magnitude. They act
where a real fault would: on the sensors as the controller reads them (encoders,
wrist sensors, the stereo stream), on the robot's motors, or on the world (an
object moved, a push). The controller is not told; it has to notice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from dualservo.errors import SettingsError, unknown_choice
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.sim.settings import FAULT_KINDS, PROCESS_FAULTS, FaultSettings

__all__ = ["FAULT_KINDS", "PROCESS_FAULTS", "FaultInjector", "FaultSettings"]


@dataclass(frozen=True, slots=True)
class _Fault:
    settings: FaultSettings
    start: float  # [s] drawn
    end: float  # [s]
    direction: np.ndarray  # (3,) unit

    def active(self, time: float) -> bool:
        return self.start - 1e-9 <= time < self.end - 1e-9


class FaultInjector:
    """The faults of one run, resolved against the model: their times drawn, their targets found."""

    def __init__(self, faults: tuple[FaultSettings, ...], model: mujoco.MjModel, profile: RobotProfile,
                 rng: np.random.Generator) -> None:
        self.model = model
        self.profile = profile
        self.faults: list[_Fault] = []
        self._delay: list[float] = []  # [s] of each fault, from the start of its phase (``after``) to its window
        for k, fault in enumerate(faults):
            delay = fault.start_s + (rng.uniform(0.0, fault.jitter_s) if fault.jitter_s > 0 else 0.0)
            self._delay.append(delay)
            start = math.inf if fault.after else delay  # timed from a phase: not before the robot gets there
            direction = np.asarray(fault.direction, dtype=float)
            self.faults.append(_Fault(fault, start, start + fault.duration_s, direction / np.linalg.norm(direction)))
            self._check_target(k, fault)
        self._done: set[int] = set()  # faults that happen once and have
        self._pushed: set[int] = set()  # bodies pushed last step
        self._anchors: dict[int, np.ndarray] = {}  # where each push on a hand began, K [m]
        self.push_force = 0.0  # [N] the pushes' largest force in the last step (truth, for evaluation)

    def _check_target(self, k: int, fault: FaultSettings) -> None:
        where = f"sim.faults[{k}].target"
        kind, target = fault.kind, fault.target
        if kind in ("occlude_marker", "wrench_spike", "wrench_nan") and target not in SIDES:
            raise SettingsError(f"{where}: {unknown_choice('hand', target, SIDES)}")
        if kind in ("encoder_jump", "encoder_nan", "joint_stuck") and target not in self.profile.joint_names:
            raise SettingsError(f"{where}: {unknown_choice('joint', target, self.profile.joint_names)}")
        a_body = kind == "push" and (target in SIDES or target == "platform")
        if kind in ("move_object", "remove_object", "push") and not a_body and self._free_joint(target) is None:
            raise SettingsError(f"{where}: no object {target!r} in this scene (a push also takes "
                                f"{', '.join(SIDES)}, platform)")

    def phase(self, name: str, time: float) -> None:
        """The robot is in the task phase ``name`` at ``time`` (the experiment says so): the windows of the faults
        timed from it start counting, the first time it comes."""
        for k, f in enumerate(self.faults):
            if f.settings.after == name and math.isinf(f.start):
                start = time + self._delay[k]
                self.faults[k] = replace(f, start=start, end=start + f.settings.duration_s)

    def windows(self) -> list[tuple[FaultSettings, float, float]]:
        """Each fault with its window as drawn [s] (infinite: timed from a phase that has not come)."""
        return [(f.settings, f.start, f.end) for f in self.faults]

    def _of(self, kind: str, time: float) -> list[_Fault]:
        return [f for f in self.faults if f.settings.kind == kind and f.active(time)]

    @property
    def empty(self) -> bool:
        return not self.faults

    # --- the sensors ---------------------------------------------------------------------

    def encoders(self, time: float, q: np.ndarray) -> np.ndarray:
        for f in self._of("encoder_jump", time):
            q[self.profile.index([f.settings.target])[0]] += math.radians(f.settings.magnitude)
        for f in self._of("encoder_nan", time):
            q[self.profile.index([f.settings.target])[0]] = np.nan
        return q

    def wrench(self, time: float, side: Side, force: np.ndarray, torque: np.ndarray) -> None:
        """Changes the readings in place."""
        for f in self._of("wrench_spike", time):
            if f.settings.target == side:
                force += f.settings.magnitude * f.direction
        for f in self._of("wrench_nan", time):
            if f.settings.target == side:
                force[:] = np.nan

    def dropped(self, capture: float) -> bool:
        return bool(self._of("drop_frames", capture))

    def frozen(self, capture: float) -> bool:
        return bool(self._of("freeze_frames", capture))

    def extra_latency(self, capture: float) -> float:
        return sum(f.settings.magnitude for f in self._of("latency_spike", capture))

    def hidden_geoms(self, capture: float) -> frozenset[int]:
        """Geoms the eyes do not see in a frame captured now (an occluded marker)."""
        return frozenset(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM,
                                           self.profile.arms[f.settings.target].marker_frame)
                         for f in self._of("occlude_marker", capture))

    # --- the robot and the world ---------------------------------------------------------

    def stuck(self, time: float) -> np.ndarray:
        """Indices (profile order) of joints whose motors do not move now."""
        return self.profile.index([f.settings.target for f in self._of("joint_stuck", time)])

    def process_faults(self, time: float) -> frozenset[str]:
        """The controller's process faults due now (``PROCESS_FAULTS``; the experiment deals them): a crash once
        its start has come (the process stays dead), a hang within its window."""
        return frozenset(f.settings.kind for f in self.faults
                         if (f.settings.kind == "perception_crash" and time >= f.start - 1e-9)
                         or (f.settings.kind == "perception_hang" and f.active(time)))

    def extra_substeps(self, time: float) -> int:
        """Physics steps added to this control period (a late controller: the command is held longer)."""
        late = sum(f.settings.magnitude for f in self._of("slow_period", time))
        return int(round(late / self.model.opt.timestep))

    def disturb(self, time: float, data: mujoco.MjData) -> None:
        """Before a physics step: objects moved or taken away once; pushes while they last."""
        for k, f in enumerate(self.faults):
            kind = f.settings.kind
            if kind in ("move_object", "remove_object") and k not in self._done and time >= f.start - 1e-9:
                self._done.add(k)
                self._relocate(data, f)
        for body in self._pushed:
            data.xfrc_applied[body, :3] = 0.0
        self._pushed = set()
        self.push_force = 0.0
        for k, f in enumerate(self.faults):
            if f.settings.kind != "push" or not f.active(time):
                self._anchors.pop(k, None)
                continue
            body = self._body(f.settings.target)
            force = f.settings.magnitude
            if f.settings.target in SIDES:  # a person's hand moving on through a spring: it gives if the robot does
                site = self.model.site(self.profile.arms[f.settings.target].tcp_frame).id
                start = self._anchors.setdefault(k, np.array(data.site_xpos[site]))
                anchor = start + f.settings.speed * (time - f.start) * f.direction
                depth = float((anchor - data.site_xpos[site]) @ f.direction)
                force = min(force, f.settings.stiffness * max(depth, 0.0))
            data.xfrc_applied[body, :3] += force * f.direction
            self.push_force = max(self.push_force, force)
            self._pushed.add(body)

    def _relocate(self, data: mujoco.MjData, f: _Fault) -> None:
        joint = self._free_joint(f.settings.target)
        assert joint is not None
        adr, dof = self.model.jnt_qposadr[joint], self.model.jnt_dofadr[joint]
        if f.settings.kind == "move_object":
            data.qpos[adr : adr + 3] += f.settings.magnitude * f.direction
        else:  # away from the counter, onto the floor, out of every view
            data.qpos[adr : adr + 3] = (-8.0, 8.0, 0.3)
        data.qvel[dof : dof + 6] = 0.0

    def _free_joint(self, body_name: str) -> int | None:
        body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body_name)
        if body < 0:
            return None
        for joint in range(self.model.body_jntadr[body], self.model.body_jntadr[body] + self.model.body_jntnum[body]):
            if self.model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
                return int(joint)
        return None

    def _body(self, target: str) -> int:
        if target in SIDES:
            site = self.model.site(self.profile.arms[target].tcp_frame).id
            return int(self.model.site_bodyid[site])
        name = self.profile.base_frame if target == "platform" else target
        return int(self.model.body(name).id)
