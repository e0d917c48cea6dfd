"""The controller's own kinematic model of the robot (paper II-C, III-B).

Pinocchio loads the very description file the simulator loads, so the two can
only differ by the reality gap the simulator adds. :class:`KinematicState`
holds one joint vector and guarantees that every pose and Jacobian it returns
belongs to that vector (like mink's and pink's ``Configuration``).

World here means the controller's world W: the odometry frame, i.e. the
platform frame at start-up. The controller never knows the kitchen frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from dualservo.errors import ModelError, unknown_choice
from dualservo.model.calibration import ArmCalibration, apply_arm_calibration
from dualservo.robot.description import is_urdf, urdf_text
from dualservo.robot.profile import RobotProfile
from dualservo.robot.types import frozen_array


def load_nominal(profile: RobotProfile, arm_calibration: str = "") -> NominalModel:
    """The controller's model of ``profile``, with the arm calibration file ``arm_calibration`` (empty: none)."""
    return NominalModel(profile, ArmCalibration.load(arm_calibration) if arm_calibration else None)


class NominalModel:
    """The robot description as Pinocchio sees it, plus name lookups."""

    def __init__(self, profile: RobotProfile, arm_calibration: ArmCalibration | None = None) -> None:
        """``arm_calibration``: the arms as `dualservo calibrate arms` measured them (None: the description's)."""
        self.profile = profile
        self.arm_calibration = arm_calibration
        path = str(profile.description_path)
        try:
            if is_urdf(profile.description_path):  # with the adapter's platform and frames (robot/description.py)
                self.model = pin.buildModelFromXML(urdf_text(profile.description_path, profile.adapter))
            else:
                self.model = pin.buildModelFromMJCF(path)
        except Exception as e:  # Pinocchio raises plain RuntimeErrors
            raise ModelError(f"{path}: Pinocchio cannot load the description: {e}") from None
        if self.model.nq != profile.nq or self.model.nv != profile.nq:
            raise ModelError(
                f"{path}: Pinocchio sees {self.model.nq} joint coordinates, the profile {profile.nq}"
            )
        if arm_calibration is not None:
            apply_arm_calibration(self.model, profile, arm_calibration)
        self.lower = np.array(self.model.lowerPositionLimit)  # (nq,) [rad, m]
        self.upper = np.array(self.model.upperPositionLimit)  # (nq,)
        unlimited = ~np.isfinite(self.lower) | ~np.isfinite(self.upper)
        self.lower[unlimited] = -np.inf
        self.upper[unlimited] = np.inf
        self._frames = {f.name: i for i, f in enumerate(self.model.frames)}

    def frame_id(self, name: str) -> int:
        try:
            return self._frames[name]
        except KeyError:
            raise ModelError(unknown_choice("frame", name, self._frames)) from None

    def state(self, q: np.ndarray | None = None) -> KinematicState:
        """A fresh kinematic state, at ``q`` or at the zero configuration."""
        return KinematicState(self, np.zeros(self.model.nq) if q is None else q)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` with every coordinate inside the description's limits."""
        return np.clip(q, self.lower, self.upper)


class KinematicState:
    """Forward kinematics of one joint vector, always up to date (mink's and pink's ``Configuration``).

    Work is done when first asked for and then kept until the next :meth:`update`:
    all frame placements on the first pose request, and a frame's Jacobian (with
    the placements of its own chain) on the first request for that frame. So a
    tick that moves both arms and reads a few poses runs each kinematic pass once.
    """

    def __init__(self, nominal: NominalModel, q: np.ndarray) -> None:
        self.nominal = nominal
        self._model = nominal.model
        self._data = nominal.model.createData()
        self._jacobians: dict[int, np.ndarray] = {}
        self._poses: dict[int, np.ndarray] = {}  # frame id: its pose, once asked for
        self.update(q)

    @property
    def q(self) -> np.ndarray:
        """(nq,) the joint vector [rad, m] (read-only)."""
        return self._q

    def update(self, q: np.ndarray) -> None:
        """Move to ``q``; poses and Jacobians asked for from now on belong to it."""
        q = frozen_array(q)  # a reading's joint vector is frozen already and taken as it is
        if q.shape != (self._model.nq,):
            raise ModelError(f"expected a joint vector of {self._model.nq}, got shape {q.shape}")
        self._q = q
        self._placements_fresh = False
        self._jacobians.clear()
        self._poses.clear()

    def _placements(self) -> pin.StdVec_SE3:
        if not self._placements_fresh:
            pin.framesForwardKinematics(self._model, self._data, self._q)
            self._placements_fresh = True
        return self._data.oMf

    def T_world(self, frame: str) -> np.ndarray:
        """(4, 4) pose of ``frame`` in the world W (a fresh array)."""
        frame_id = self.nominal.frame_id(frame)
        T = self._poses.get(frame_id)
        if T is None:  # a tick asks for the same few frames many times
            T = self._poses[frame_id] = self._placements()[frame_id].homogeneous
        return T.copy()

    def T(self, base: str, frame: str) -> np.ndarray:
        """(4, 4) pose of ``frame`` in ``base``: T_base_frame."""
        placements = self._placements()
        oMb = placements[self.nominal.frame_id(base)]
        oMf = placements[self.nominal.frame_id(frame)]
        return np.array((oMb.actInv(oMf)).homogeneous)

    def jacobian(self, frame: str, columns: np.ndarray | None = None) -> np.ndarray:
        """(6, n) Jacobian of ``frame``: linear then angular velocity, world axes, at the frame origin.

        ``columns`` selects joint coordinates (for example one arm's); default all.
        """
        J = self.frame_jacobian(self.nominal.frame_id(frame))
        return J if columns is None else J[:, columns]

    def frame_jacobian(self, frame_id: int) -> np.ndarray:
        """(6, nq) Jacobian of the frame with Pinocchio id ``frame_id`` (see :meth:`jacobian`); read-only."""
        J = self._jacobians.get(frame_id)
        if J is None:  # the frame's chain only; the same placements a full pass gives
            J = pin.computeFrameJacobian(self._model, self._data, self._q, frame_id, pin.LOCAL_WORLD_ALIGNED)
            J.flags.writeable = False
            self._jacobians[frame_id] = J
        return J
