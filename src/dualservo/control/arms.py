"""Both arms for one tick: wrist forces, the force behaviour a task asks for, and each arm's servo (IV-D, IV-E).

Force behaviours: ``safety`` (a pushed hand gives way and its task pull fades,
IV-D), ``release`` (the same from a lighter touch: a hand backing off frees
itself), ``internal`` (in a two-handed grasp the hands ease the internal force
of the closed chain, IV-E) or ``off``. A hand without a target holds the pose it
had when its task ended, and still gives way to a push. While a person guides
the arms (teaching) they are commanded no motion.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from dualservo.control.features import FramePoseFeature, HeldObjectFeature
from dualservo.control.force import ExternalForce, internal_offsets, safety_response
from dualservo.control.pbvs import ArmServo, ServoStep
from dualservo.control.settings import ControlSettings
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.robot.profile import SIDES, Side
from dualservo.robot.types import Wrench, freeze

FORCE_MODES = ("safety", "release", "internal", "off")
GIVING_WAY = frozenset({"safety", "release"})  # the modes in which a free hand gives way to a push


class ArmsControl:
    def __init__(self, nominal: NominalModel, settings: ControlSettings) -> None:
        self.profile = nominal.profile
        self.settings = settings
        self.servos = {side: ArmServo(nominal, side, settings.arm) for side in SIDES}
        self.forces = {side: ExternalForce(settings.force) for side in SIDES}
        self._hold: dict[Side, np.ndarray | None] = {side: None for side in SIDES}
        self._carried: dict[Side, HeldObjectFeature] = {}

    def _R_sensor(self, state: KinematicState, side: Side) -> np.ndarray:
        return state.T_world(self.profile.arms[side].ft_frame)[:3, :3]

    def sense(self, state: KinematicState, time: float, wrenches: Mapping[Side, Wrench]) -> dict[Side, np.ndarray]:
        """(3,) filtered external force on each hand [N], world axes."""
        return {side: self.forces[side].update(time, self._R_sensor(state, side), np.asarray(wrenches[side].force))
                for side in SIDES}

    def tare(self, state: KinematicState, sides: frozenset[Side], wrenches: Mapping[Side, Wrench]) -> None:
        """Take the present load on these hands as the zero of their external force (from the next tick)."""
        for side in sides:
            self.forces[side].tare(self._R_sensor(state, side), np.asarray(wrenches[side].force))

    def pushed(self, forces: Mapping[Side, np.ndarray]) -> bool:
        """A hand meets something beyond the safety threshold (the platform then stops)."""
        return max(float(np.linalg.norm(f)) for f in forces.values()) > self.settings.force.safety_threshold

    def step(self, state: KinematicState, targets: Mapping[Side, np.ndarray | None],
             estimates: Mapping[Side, np.ndarray], forces: Mapping[Side, np.ndarray], force_mode: str,
             feedforward: Mapping[Side, np.ndarray], guided: bool = False,
             held: Mapping[Side, np.ndarray] | None = None) -> dict[Side, ServoStep | None]:
        """Each arm's servo step towards its target (``estimates``: the fused TCP poses); None if guided.

        A hand in ``held`` carries an object at T_tcp_object: its target is the object's desired pose (eq. 7)
        and its servo moves the object's frame, estimated from the hand's (eq. 6).
        """
        if force_mode not in FORCE_MODES:
            raise ValueError(f"unknown force mode {force_mode!r}; choose from {', '.join(FORCE_MODES)}")
        if guided:  # a person moves the arms; they stay where they are left
            self._hold = {side: None for side in SIDES}
            return {side: None for side in SIDES}
        velocities: dict[Side, np.ndarray | None] = {side: feedforward.get(side) for side in SIDES}
        weights = {side: 1.0 for side in SIDES}
        offsets: dict[Side, np.ndarray] = {}
        if force_mode in GIVING_WAY:
            for side in SIDES:
                response = safety_response(forces[side], self.settings.force, force_mode == "release")
                if response.active:  # pushed: give way along the force
                    velocities[side] = _plus_velocity(velocities[side], response.velocity)
                    weights[side] = response.task_weight
        elif force_mode == "internal":
            left, right, _ = internal_offsets(forces["left"], forces["right"], estimates["left"][:3, 3],
                                              estimates["right"][:3, 3], self.settings.force)
            offsets = {"left": left, "right": right}
        steps: dict[Side, ServoStep | None] = {}
        for side in SIDES:
            target, estimate = targets.get(side), estimates[side]
            if target is None:  # no task for this hand: it holds where it is
                estimate = state.T_world(self.profile.arms[side].tcp_frame)
                hold = self._hold[side]
                target = self._hold[side] = estimate if hold is None else hold
            else:
                self._hold[side] = None
                if side in offsets:
                    target = np.array(target)
                    target[:3, 3] += offsets[side]
            feature = None
            if held and side in held and self._hold[side] is None:
                feature = self._carrying(side, held[side])
                estimate = estimate @ feature.T_frame_object
            steps[side] = self.servos[side].step(state, target, estimate, velocities[side], weights[side], feature)
        return steps

    def _carrying(self, side: Side, T_tcp_object: np.ndarray) -> HeldObjectFeature:
        """The servo feature of the object a hand holds at ``T_tcp_object``."""
        feature = self._carried.get(side)
        if feature is None or not np.array_equal(feature.T_frame_object, T_tcp_object):
            hand = self.servos[side].feature
            assert isinstance(hand, FramePoseFeature)
            feature = self._carried[side] = HeldObjectFeature(hand, T_tcp_object)
        return feature

    def command(self, steps: Mapping[Side, ServoStep | None]) -> dict[Side, np.ndarray]:
        """Joint velocities of both arms from their steps (zero for a guided arm)."""
        return {side: freeze(step.qd) if step is not None else np.zeros(len(self.profile.arms[side].joints))
                for side, step in steps.items()}


def _plus_velocity(feedforward: np.ndarray | None, velocity: np.ndarray) -> np.ndarray:
    """A velocity (3,) added to a feedforward that is a velocity (3,) or a twist (6,), or none."""
    if feedforward is None:
        return velocity
    combined = np.array(feedforward, dtype=float)
    combined[:3] += velocity
    return combined
