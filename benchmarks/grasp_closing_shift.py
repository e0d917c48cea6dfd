"""How far the pour's objects move in the hand while its fingers close (simulator truth; a diagnostic).

Run: ``.venv/bin/python benchmarks/grasp_closing_shift.py | tee docs/results/bench/grasp_closing_shift.txt``.
Prints figures; asserts nothing.

Why the pour is taught with the fingers closed (``dualservo.teaching``): the relation with the hand open at the grasp
pose is not the one that carries the object (eq. 6). The teaching guide puts the true TCP exactly at the designed
grasp pose in the teaching layout (robot seed 424, the carton full), the fingers are closed at once, as the grasp
closes them, and held closed for 1.5 s, the arm commanded still; then the object's pose relative to the TCP is
compared with the one before closing. The carton is also tried at its grasp before 2026-12-17, the TCP 15 mm short
of its axis instead of 25.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

import dualservo.sim  # noqa: F401  (picks the OpenGL platform before mujoco loads)
from dualservo.experiments.pour import CARTON_HAND, CUP_HAND, hand_pose
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.robot import SIDES, Command, load_profile
from dualservo.settings import load_settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.guide import TeachingGuide

CASES = (("cup", "left", CUP_HAND), ("carton", "right", CARTON_HAND),
         ("carton", "right", {**CARTON_HAND, "back": 0.015}))  # the carton's grasp before 2026-12-17


def shift(name: str, side: str, hand: dict[str, float], seed: int = 424) -> str:
    scenario = SCENARIOS["pour"]
    backend = SimBackend(load_settings(overrides={**scenario.teaching_scene(load_profile("armar3")), "seed": seed},
                                       defaults=scenario.scene()))
    guide, truth = TeachingGuide(backend), SimTruth(backend)
    site = backend.model.site(backend.profile.arms[side].tcp_frame).id  # type: ignore[index]
    guide.move_hand(side, guide.object_pose(name) @ hand_pose(**hand))  # type: ignore[arg-type]

    def tcp() -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = backend.data.site_xmat[site].reshape(3, 3), backend.data.site_xpos[site]
        return T

    before, tcp0, object0 = np.linalg.inv(tcp()) @ truth.T_kitchen_object(name), tcp(), truth.T_kitchen_object(name)
    ticks = int(1.5 / backend.control_period)
    for _ in range(ticks):  # closed at once, as the grasp closes them
        backend.send(Command.zero(backend.profile, hands={s: 1.0 if s == side else 0.0 for s in SIDES}))
        backend.step()
    after = np.linalg.inv(tcp()) @ truth.T_kitchen_object(name)
    moved = (after[:3, 3] - before[:3, 3]) * 1e3
    turned = np.degrees(Rotation.from_matrix(before[:3, :3].T @ after[:3, :3]).magnitude())
    world = (truth.T_kitchen_object(name)[:3, 3] - object0[:3, 3]) * 1e3
    hand_moved = (tcp()[:3, 3] - tcp0[:3, 3]) * 1e3
    backend.close()
    return (f"{name}, {side} hand, TCP {hand['back'] * 1e3:.0f} mm short of the axis: moved in the hand by "
            f"{np.linalg.norm(moved):.1f} mm (TCP frame x y z: {moved[0]:+.1f} {moved[1]:+.1f} {moved[2]:+.1f}) and "
            f"{turned:.1f} deg; in the world the object moved {np.linalg.norm(world):.1f} mm, the TCP "
            f"{np.linalg.norm(hand_moved):.1f} mm")


if __name__ == "__main__":
    for case in CASES:
        print(shift(*case))
