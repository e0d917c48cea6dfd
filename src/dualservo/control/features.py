"""Servo features: what a servo law closes, as an error and its Jacobian (ViSP's ``vpFeature``, mink's tasks).

A feature takes the tick's kinematic state, a target pose and the current
estimate of the servoed frame, and gives the 6-D error (position [m], then
rotation vector [rad], world axes) and the (6, n) Jacobian of that frame for
the joints it moves, so that dx = J qd.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import pinocchio as pin

from dualservo.control import kernel
from dualservo.geometry import pose_error
from dualservo.model.nominal import KinematicState, NominalModel


class Feature(Protocol):
    joints: np.ndarray  # (n,) joint coordinates the feature moves

    def error(self, state: KinematicState, T_world_target: np.ndarray,
              T_world_estimate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(e (6,), J (6, n)): the error target - estimate and the Jacobian of the servoed frame."""
        ...


class FramePoseFeature:
    """The pose of one frame of the model, e.g. a hand's TCP (eq. 5).

    For a hand the estimate is the fused hand pose: position from vision
    (eq. 1-2), orientation from forward kinematics, which vision does not measure.
    """

    def __init__(self, nominal: NominalModel, frame: str, joints: np.ndarray) -> None:
        self.frame = frame
        self.frame_id = nominal.frame_id(frame)
        self.joints = np.asarray(joints)
        contiguous = bool(np.all(np.diff(self.joints) == 1))
        self._columns = slice(int(self.joints[0]), int(self.joints[-1]) + 1) if contiguous else self.joints

    def jacobian(self, state: KinematicState) -> np.ndarray:
        """(6, n) Jacobian of the frame at its origin, world axes."""
        return state.frame_jacobian(self.frame_id)[:, self._columns]

    def error(self, state: KinematicState, T_world_target: np.ndarray,
              T_world_estimate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # geometry.pose_error, compiled: this runs for each arm at every tick (a test holds the two equal)
        return kernel.pose_error(T_world_target, T_world_estimate), self.jacobian(state)


class HeldObjectFeature:
    """The pose of an object held rigidly at ``T_frame_object`` in a frame (decoupled manipulation, IV-E).

    The object's twist is the hand's moved to the object's origin:
    v_o = v_h + w x r, with r = R_world_frame p_frame_object, so J_o = [[I, -[r]x], [0, I]] J_h.
    Target and estimate are poses of the object.
    """

    def __init__(self, hand: FramePoseFeature, T_frame_object: np.ndarray) -> None:
        self.hand = hand
        self.joints = hand.joints
        self.T_frame_object = np.array(T_frame_object, dtype=float)

    def error(self, state: KinematicState, T_world_target: np.ndarray,
              T_world_estimate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        J_hand = self.hand.jacobian(state)
        R_world_frame = T_world_estimate[:3, :3] @ self.T_frame_object[:3, :3].T
        r = R_world_frame @ self.T_frame_object[:3, 3]  # from the frame's origin to the object's, world axes
        J = J_hand.copy()
        J[:3] -= pin.skew(r) @ J_hand[3:]
        return pose_error(T_world_estimate, T_world_target), J
