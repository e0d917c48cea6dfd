"""A person in the simulated kitchen: puts the robot and objects where a test needs them.

Tests, calibration targets and the teaching stand-in (paper IV-C: a person
guides the hands with zero-force control) move the *true* robot and objects
through this class. The control loop never holds one.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.sim.backend import SimBackend


class SimOperator:
    """Moves true things in a :class:`SimBackend`."""

    def __init__(self, backend: SimBackend) -> None:
        self._backend = backend

    def place_robot(self, q_encoder: np.ndarray) -> None:
        """Put every servoed joint where its encoder would read ``q_encoder``, at rest.

        The platform and finger coordinates of ``q_encoder`` are ignored. The
        true link angles are the encoder angles minus the gap's offsets; sag
        appears only once physics runs.
        """
        b = self._backend
        servo = b._servo
        b._motor[servo] = np.clip(q_encoder[servo], b._lower[servo], b._upper[servo])
        b.data.qpos[b._qpos[servo]] = b._motor[servo] - b._offsets[servo]
        b.data.qvel[b._dof[servo]] = 0.0
        b._drive(0.0)
        mujoco.mj_forward(b.model, b.data)

    def place_robot_true(self, q_true: np.ndarray, joints: np.ndarray) -> None:
        """Put the ``joints`` (description indices) at true angles ``q_true``; encoders then read them plus offsets."""
        b = self._backend
        b._motor[joints] = q_true + b._offsets[joints]
        b.data.qpos[b._qpos[joints]] = q_true
        b.data.qvel[b._dof[joints]] = 0.0
        b._drive(0.0)
        mujoco.mj_forward(b.model, b.data)

    def place_object(self, name: str, T_kitchen_object: np.ndarray) -> None:
        """Put a free object at a pose in the kitchen frame, at rest."""
        b = self._backend
        joint = b.model.joint(f"{name}_free")
        adr, dof = joint.qposadr[0], joint.dofadr[0]
        b.data.qpos[adr : adr + 3] = T_kitchen_object[:3, 3]
        b.data.qpos[adr + 3 : adr + 7] = Rotation.from_matrix(T_kitchen_object[:3, :3]).as_quat(scalar_first=True)
        b.data.qvel[dof : dof + 6] = 0.0
        mujoco.mj_forward(b.model, b.data)

    def push(self, body: str, force: np.ndarray) -> None:
        """Apply a constant force [N] (kitchen axes) at a body's origin until changed."""
        b = self._backend
        body_id = b.model.body(body).id
        b.data.xfrc_applied[body_id, :3] = force
        b.data.xfrc_applied[body_id, 3:] = 0.0
