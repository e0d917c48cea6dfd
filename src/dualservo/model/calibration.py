"""The arms' kinematic calibration: what `dualservo calibrate arms` measured, applied to the nominal model.

A wire-driven arm is not its description (paper III): its joints read off by an
offset, its links are a few millimetres longer or shorter, the balls on its hand
sit a millimetre from where the description puts them. Visual servoing copes with
that near a fixation (eq. 1-2); a hand out of view follows forward kinematics,
whose error changes with the configuration. The calibration (``calibration/arms``)
fits, per arm, each joint's encoder offset, the shift of each joint's origin in
its parent link and the shift of each ball on the hand, from the hand's balls
seen in many configurations. Applied here to the Pinocchio model, every pose and
Jacobian the controller computes is the calibrated one:

* a joint's offset d turns its placement: M_j R(a, q + d) = (M_j R(a, d)) R(a, q),
  so the model reads the encoders as they are and the limits stay the encoders';
* a joint's shift moves its placement's origin, in the parent link's axes;
* a ball's shift moves its frame on the link that carries it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pinocchio as pin

from dualservo.errors import ModelError
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.tomlfile import TomlFile

Vector3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ArmKinematics:
    """One arm's corrections, each by the name of its joint or ball frame."""

    joint_offsets_deg: dict[str, float] = field(default_factory=dict)  # model angle = encoder reading + offset
    joint_shifts_mm: dict[str, Vector3] = field(default_factory=dict)  # each joint's origin, parent link's axes
    marker_shifts_mm: dict[str, Vector3] = field(default_factory=dict)  # each ball's centre, its link's axes
    poses: int = 0  # configurations the fit used
    rms_mm: float = 0.0  # the balls' residual after the fit [mm]
    rms_before_mm: float = 0.0  # and with the description's kinematics [mm]


@dataclass(frozen=True, slots=True)
class ArmCalibration(TomlFile):
    """A calibration file's content."""

    HEADER: ClassVar[str] = (
        "Arm calibration written by `dualservo calibrate arms`.\n"
        "Per arm: each joint's encoder offset [deg] (model angle = reading + offset), each joint's origin\n"
        "shift in its parent link [mm] and each hand ball's shift on its link [mm]."
    )

    robot: str
    left: ArmKinematics = field(default_factory=ArmKinematics)
    right: ArmKinematics = field(default_factory=ArmKinematics)

    def arm(self, side: Side) -> ArmKinematics:
        return self.left if side == "left" else self.right


def joint_axis(model: pin.Model, joint_id: int) -> np.ndarray:
    """(3,) a revolute joint's axis in its own frame (raises ModelError for any other kind)."""
    joint = model.joints[joint_id]
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    S = np.array(data.S).reshape(6, -1)
    if S.shape[1] != 1 or np.linalg.norm(S[:3]) > 1e-9 or abs(np.linalg.norm(S[3:]) - 1.0) > 1e-9:
        raise ModelError(f"joint {model.names[joint_id]}: only revolute arm joints can be calibrated")
    return S[3:, 0]


def apply_arm_calibration(model: pin.Model, profile: RobotProfile, calibration: ArmCalibration) -> None:
    """Change ``model`` (in place) into the calibrated arms' model."""
    if calibration.robot != profile.name:
        raise ModelError(f"the arm calibration is of {calibration.robot}, not of {profile.name}")
    frames = {f.name: i for i, f in enumerate(model.frames)}
    for side in SIDES:
        arm, kinematics = profile.arms[side], calibration.arm(side)
        for name in set(kinematics.joint_offsets_deg) | set(kinematics.joint_shifts_mm):
            if name not in arm.joints:
                raise ModelError(f"arm calibration: {name} is not a joint of the {side} arm")
            joint = model.getJointId(name)
            turn = pin.exp3(joint_axis(model, joint) * np.radians(kinematics.joint_offsets_deg.get(name, 0.0)))
            placement = model.jointPlacements[joint]
            shift = np.array(kinematics.joint_shifts_mm.get(name, (0.0, 0.0, 0.0))) * 1e-3
            model.jointPlacements[joint] = pin.SE3(placement.rotation @ turn, placement.translation + shift)
        for name, shift in kinematics.marker_shifts_mm.items():
            if name not in arm.marker_frames:
                raise ModelError(f"arm calibration: {name} is not a ball of the {side} hand")
            placement = model.frames[frames[name]].placement
            model.frames[frames[name]].placement = pin.SE3(placement.rotation,
                                                           placement.translation + np.array(shift) * 1e-3)
