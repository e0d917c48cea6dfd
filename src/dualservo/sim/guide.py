"""The person who guides the robot's hands when a task is taught (paper IV-C).

On the real robot a person moves the hands, under zero-force control, to the
poses the task needs. Here the simulator plays that person: it knows where the
object truly is and moves the *true* arm until the true TCP sits at the wanted
pose relative to the true object. This class, and only this class, may move the
true robot for teaching; what is then stored is measured visually by the
controller (``dualservo.teaching``), exactly as during servoing.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import mujoco
import numpy as np

from dualservo.errors import ModelError
from dualservo.geometry import rotation_error
from dualservo.robot.profile import Side
from dualservo.sim.backend import SimBackend
from dualservo.sim.operator import SimOperator
from dualservo.sim.truth import SimTruth


class TeachingGuide:
    def __init__(self, backend: SimBackend) -> None:
        self.backend = backend
        self.truth = SimTruth(backend)
        self.operator = SimOperator(backend)

    def object_pose(self, name: str) -> np.ndarray:
        """The object's true pose T_kitchen_object (4, 4)."""
        return self.truth.T_kitchen_object(name)

    def move_hand(self, side: Side, T_kitchen_tcp: np.ndarray, iterations: int = 200, exact: bool = True) -> float:
        """Move the true arm so that the true TCP reaches ``T_kitchen_tcp``; returns the miss [m].

        The person starts from where the arm is. ``exact`` (a pose to be taught): if the arm gets stuck on the
        way (a joint at its limit), again from the profile's ``ready`` posture, as a person would lead the arm
        round, and a pose it still cannot reach is an error that says by how much it missed. Otherwise (taking
        the hand away) as far as it goes.
        """
        b = self.backend
        joints = b.profile.index(b.profile.arms[side].joints)
        starts = [np.array(b.data.qpos[b._qpos[joints]])]
        if exact and "ready" in b.profile.postures:
            starts.append(b.profile.posture("ready")[joints])
        best: tuple[float, np.ndarray] | None = None
        for start in starts:
            miss, q = self._solve(side, T_kitchen_tcp, start, iterations)
            if best is None or miss < best[0]:
                best = (miss, q)
            if miss < 1e-3:
                break
        assert best is not None
        if exact and best[0] > 5e-3:
            raise ModelError(f"the teaching guide cannot put the {side} hand where the task wants it: "
                             f"{best[0] * 1e3:.0f} mm short (out of the arm's reach from here)")
        self.operator.place_robot_true(best[1], joints)
        return best[0]

    def _solve(self, side: Side, T_kitchen_tcp: np.ndarray, start: np.ndarray, iterations: int,
               ) -> tuple[float, np.ndarray]:
        """Damped least squares on the true arm from ``start``: (the miss [m], the arm's true angles)."""
        b = self.backend
        model, profile = b.model, b.profile
        arm = profile.arms[side]
        joints = profile.index(arm.joints)
        data = mujoco.MjData(model)
        data.qpos[:] = b.data.qpos
        data.qpos[b._qpos[joints]] = start
        site = model.site(arm.tcp_frame).id
        dofs = b._dof[joints]
        adr = b._qpos[joints]
        lower, upper = b._lower[joints], b._upper[joints]
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        for _ in range(iterations):
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            p = data.site_xpos[site]
            R = data.site_xmat[site].reshape(3, 3)
            error = np.r_[T_kitchen_tcp[:3, 3] - p, 0.3 * rotation_error(R, T_kitchen_tcp[:3, :3])]
            if np.linalg.norm(error[:3]) < 1e-5 and np.linalg.norm(error[3:]) < 1e-4:
                break
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            J = np.r_[jacp[:, dofs], 0.3 * jacr[:, dofs]]
            step = J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(6), error)
            data.qpos[adr] = np.clip(data.qpos[adr] + np.clip(step, -0.1, 0.1), lower, upper)
        mujoco.mj_kinematics(model, data)
        return float(np.linalg.norm(T_kitchen_tcp[:3, 3] - data.site_xpos[site])), np.array(data.qpos[adr])

    @contextlib.contextmanager
    def steady(self, names: tuple[str, ...]) -> Iterator[None]:
        """The person holds the objects still while the fingers open and the hands are taken away (opening, the
        fingers push a light cup several centimetres): afterwards each stands where it was on entry."""
        poses = {name: self.object_pose(name) for name in names}
        yield
        for name, T in poses.items():
            self.operator.place_object(name, T)
