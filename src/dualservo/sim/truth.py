"""Ground truth of the simulated kitchen, for evaluation only.

Metrics, plots and tests read true poses here; the control loop never does
(it holds a :class:`~dualservo.robot.RobotBackend`, which has no truth).
Poses are in the kitchen frame K (MuJoCo's world), named ``T_kitchen_*``; the
controller's world W is odometry (the platform frame at start-up), which only
the evaluation relates to K. ``T_platform`` is relative to the true platform.
Camera frames use OpenCV axes (x right, y down, z forward), like the profile's
camera frames.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

from dualservo.geometry import transform
from dualservo.robot.profile import SIDES, Side

if TYPE_CHECKING:
    from dualservo.sim.backend import SimBackend

# MuJoCo cameras look along -z with y up; OpenCV cameras look along +z with y down.
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])


def _pose(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(4, 4) pose from MuJoCo's position (3,) and row-major rotation (9,)."""
    return transform(np.asarray(rotation).reshape(3, 3), position)


class JuiceCount(NamedTuple):
    """Where the juice's particles are: in the carton, in the cup, spilled (outside both and below the cup's
    rim: it will not get in) and on their way (outside both, above the rim)."""

    in_carton: int
    in_cup: int
    spilled: int
    in_flight: int

    @property
    def poured(self) -> int:
        """Particles that have left the carton."""
        return self.in_cup + self.spilled + self.in_flight


class SimTruth:
    """Read-only true state of a :class:`SimBackend`."""

    def __init__(self, backend: SimBackend) -> None:
        self._backend = backend
        model, profile = backend.model, backend.profile
        juice = [model.body(f"juice{k}").id for k in range(model.nbody) if _has_body(model, f"juice{k}")]
        self._juice = np.array(juice, dtype=int)
        self._robot_bodies = _subtree(model, model.body(profile.base_frame).id)
        # the hand: everything the wrist sensor carries (ARMAR-III's TCP sits on that body; PR2's on a frame of it)
        self._hand_bodies = {side: _subtree(model, int(model.site_bodyid[model.site(profile.arms[side].ft_frame).id]))
                             for side in SIDES}
        # (nbody,) which bodies are the robot's, and each hand's: a contact's bodies looked up, not searched
        self._in_robot = np.isin(np.arange(model.nbody), sorted(self._robot_bodies))
        self._in_hand = {side: np.isin(np.arange(model.nbody), sorted(bodies))
                         for side, bodies in self._hand_bodies.items()}

    @property
    def _data(self) -> mujoco.MjData:
        return self._backend.data

    def T_kitchen_body(self, name: str) -> np.ndarray:
        body = self._data.body(name)
        return _pose(body.xpos, body.xmat)

    def T_kitchen_site(self, name: str) -> np.ndarray:
        site = self._data.site(name)
        return _pose(site.xpos, site.xmat)

    def T_kitchen_camera(self, side: Side) -> np.ndarray:
        """The true pose of an eye camera as rendered, OpenCV axes."""
        camera = self._data.cam(self._backend.profile.cameras[side].device)
        return _pose(camera.xpos, camera.xmat.reshape(3, 3) @ _MJ_TO_CV)

    def T_kitchen_platform(self) -> np.ndarray:
        return self.T_kitchen_body(self._backend.profile.base_frame)

    def T_platform(self, frame: str) -> np.ndarray:
        """A site's pose relative to the true platform: T_P_frame."""
        return np.linalg.inv(self.T_kitchen_platform()) @ self.T_kitchen_site(frame)

    def T_kitchen_tcp(self, side: Side) -> np.ndarray:
        return self.T_kitchen_site(self._backend.profile.arms[side].tcp_frame)

    def marker_position(self, side: Side) -> np.ndarray:
        """(3,) centre of the hand marker ball in K [m]."""
        return np.array(self._data.site(self._backend.profile.arms[side].marker_frame).xpos)

    def T_kitchen_object(self, name: str) -> np.ndarray:
        return self.T_kitchen_body(name)

    def q(self) -> np.ndarray:
        """(nq,) true joint positions, description order (platform: true pose in K)."""
        return np.array(self._data.qpos[self._backend._qpos])

    def hand_contact_force(self, side: Side) -> float:
        """[N] magnitude of the total contact force that things other than the robot exert on one hand."""
        model, data = self._backend.model, self._data
        if data.ncon == 0:
            return 0.0
        bodies = model.geom_bodyid[data.contact.geom[: data.ncon]]  # (ncon, 2); in arrays: the pour has
        in_hand = self._in_hand[side][bodies]  # hundreds of contacts, nearly all of them juice
        in_robot = self._in_robot[bodies]
        touching = (in_hand[:, 0] != in_hand[:, 1]) & ~(in_robot[:, 0] & in_robot[:, 1])
        total = np.zeros(3)
        wrench = np.zeros(6)
        for k in np.flatnonzero(touching):
            mujoco.mj_contactForce(model, data, int(k), wrench)
            force = data.contact.frame[k].reshape(3, 3).T @ wrench[:3]  # on body 2, from body 1
            total += force if in_hand[k, 1] else -force
        return float(np.linalg.norm(total))

    @property
    def juice_particles(self) -> int:
        return int(self._juice.size)

    def juice(self) -> JuiceCount | None:
        """Where the juice is now (None: the scene has none)."""
        if self._juice.size == 0:
            return None
        objects = self._backend.settings.objects
        points = self._data.xpos[self._juice]
        T_carton, T_cup = self.T_kitchen_object("carton"), self.T_kitchen_object("cup")
        local = (points - T_carton[:3, 3]) @ T_carton[:3, :3]
        half = objects.carton.width / 2
        in_carton = (np.abs(local[:, 0]) < half) & (np.abs(local[:, 1]) < half) & (local[:, 2] > 0) & (
            local[:, 2] < objects.carton.body_height)
        local = (points - T_cup[:3, 3]) @ T_cup[:3, :3]
        inside = (np.hypot(local[:, 0], local[:, 1]) < objects.cup.inner_radius) & (local[:, 2] > 0)
        in_cup = inside & (local[:, 2] < objects.cup.height) & ~in_carton
        outside = ~in_carton & ~in_cup
        rim = T_cup[2, 3] + objects.cup.height * T_cup[2, 2]
        spilled = outside & (points[:, 2] < rim)
        return JuiceCount(int(in_carton.sum()), int(in_cup.sum()), int(spilled.sum()),
                          int((outside & ~spilled).sum()))

    def contacts(self, geom_a: str, geom_b: str) -> int:
        """Number of active contacts between two named geoms."""
        a = self._backend.model.geom(geom_a).id
        b = self._backend.model.geom(geom_b).id
        count = 0
        for k in range(self._data.ncon):
            pair = {int(self._data.contact.geom1[k]), int(self._data.contact.geom2[k])}
            if pair == {a, b}:
                count += 1
        return count


def _has_body(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0


def _subtree(model: mujoco.MjModel, root: int) -> frozenset[int]:
    """The body ``root`` and every body below it."""
    bodies = {root}
    for body in range(model.nbody):  # parents come before children in MuJoCo's body order
        if int(model.body_parentid[body]) in bodies:
            bodies.add(body)
    return frozenset(bodies)
