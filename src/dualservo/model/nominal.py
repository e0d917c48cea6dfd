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
from dualservo.robot.profile import RobotProfile


class NominalModel:
    """The robot description as Pinocchio sees it, plus name lookups."""

    def __init__(self, profile: RobotProfile) -> None:
        self.profile = profile
        path = str(profile.description_path)
        try:
            self.model = pin.buildModelFromMJCF(path)
        except Exception as e:  # Pinocchio raises plain RuntimeErrors
            raise ModelError(f"{path}: Pinocchio cannot load the description: {e}") from None
        if self.model.nq != profile.nq or self.model.nv != profile.nq:
            raise ModelError(
                f"{path}: Pinocchio sees {self.model.nq} joint coordinates, the profile {profile.nq}"
            )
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
    """Forward kinematics of one joint vector, always up to date."""

    def __init__(self, nominal: NominalModel, q: np.ndarray) -> None:
        self.nominal = nominal
        self._data = nominal.model.createData()
        self._jacobians_fresh = False
        self.update(q)

    @property
    def q(self) -> np.ndarray:
        """(nq,) the joint vector [rad, m] (read-only)."""
        return self._q

    def update(self, q: np.ndarray) -> None:
        """Move to ``q`` and recompute forward kinematics."""
        q = np.array(q, dtype=float)
        if q.shape != (self.nominal.model.nq,):
            raise ModelError(f"expected a joint vector of {self.nominal.model.nq}, got shape {q.shape}")
        q.setflags(write=False)
        self._q = q
        pin.framesForwardKinematics(self.nominal.model, self._data, q)
        self._jacobians_fresh = False

    def T_world(self, frame: str) -> np.ndarray:
        """(4, 4) pose of ``frame`` in the world W."""
        return np.array(self._data.oMf[self.nominal.frame_id(frame)].homogeneous)

    def T(self, base: str, frame: str) -> np.ndarray:
        """(4, 4) pose of ``frame`` in ``base``: T_base_frame."""
        oMb = self._data.oMf[self.nominal.frame_id(base)]
        oMf = self._data.oMf[self.nominal.frame_id(frame)]
        return np.array((oMb.actInv(oMf)).homogeneous)

    def jacobian(self, frame: str, columns: np.ndarray | None = None) -> np.ndarray:
        """(6, n) Jacobian of ``frame``: linear then angular velocity, world axes, at the frame origin.

        ``columns`` selects joint coordinates (for example one arm's); default all.
        """
        if not self._jacobians_fresh:
            pin.computeJointJacobians(self.nominal.model, self._data, self._q)
            self._jacobians_fresh = True
        J = pin.getFrameJacobian(
            self.nominal.model, self._data, self.nominal.frame_id(frame), pin.LOCAL_WORLD_ALIGNED
        )
        return J if columns is None else J[:, columns]
