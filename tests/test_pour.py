"""The pour (experiment V-B): juice that flows and is counted, the decoupled motion's poses, carried objects."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualservo.config import build, dumps, load_toml
from dualservo.control import ArmsControl, ArmServo, FramePoseFeature, HeldObjectFeature
from dualservo.errors import SettingsError
from dualservo.experiments.pour import ABOVE, pour_poses
from dualservo.model import NominalModel
from dualservo.objects import CartonModel
from dualservo.robot import Command, RobotProfile
from dualservo.settings import load_settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.objects import juice_grid
from dualservo.sim.operator import SimOperator
from dualservo.tasks.decoupled import Motion
from dualservo.tasks.poses import TaughtTask, load_task


def _juice_scene(**overrides: object) -> SimBackend:
    scene = {"sim.gap.preset": "off", "scene.robot.posture": "tucked",
             "scene.objects": {"cup": {"position": [0.80, 0.40]}, "carton": {"position": [0.80, 0.20]}},
             "scene.juice": {"particles": 40}, **overrides}
    return SimBackend(load_settings(overrides=scene))


def test_juice_fills_the_carton_and_stays_in_it_at_rest() -> None:
    backend = _juice_scene()
    truth = SimTruth(backend)
    for _ in range(30):
        backend.send(Command.zero(backend.profile))
        backend.step()
    count = truth.juice()
    assert count is not None and truth.juice_particles == 40
    assert count.in_carton == 40 and count.poured == 0
    # the oracle: every particle centre inside the carton's walls, read straight from MuJoCo
    T = truth.T_kitchen_object("carton")
    carton = backend.settings.objects.carton
    for k in range(40):
        p = np.linalg.solve(T, np.r_[truth.T_kitchen_body(f"juice{k}")[:3, 3], 1.0])[:3]
        assert np.all(np.abs(p[:2]) < carton.width / 2 - carton.wall) and 0 < p[2] < carton.body_height
    backend.close()


def test_a_carton_turned_over_a_cup_pours_into_it_and_every_particle_is_counted_once() -> None:
    backend = _juice_scene()
    truth, operator = SimTruth(backend), SimOperator(backend)
    for _ in range(10):
        backend.send(Command.zero(backend.profile))
        backend.step()
    cup = truth.T_kitchen_object("cup")
    carton = backend.settings.objects.carton
    # The operator carries the carton (placed anew every tick, so its juice comes along through contacts): up
    # and over the cup, then turned upside down about the middle of its lid, 3 cm over the cup's rim.
    start = truth.T_kitchen_object("carton")
    lid = np.array([0.0, 0.0, carton.body_height])
    rim = cup[:3, 3] + [0.0, 0.0, backend.settings.objects.cup.height]
    over = np.eye(4)
    over[:3, 3] = rim + [0.0, 0.0, 0.05]  # upright, its base 5 cm over the rim
    turned = np.eye(4)
    turned[:3, :3] = Rotation.from_euler("x", 180, degrees=True).as_matrix()
    turned[:3, 3] = rim + [0.0, 0.0, 0.03 + carton.body_height]  # upside down, its lid 3 cm over the rim
    path = [Motion(start, over, 60, np.zeros(3)), Motion(over, turned, 60, lid), Motion(turned, turned, 1, lid)]
    counts = []
    for motion, ticks in zip(path, (60, 60, 80), strict=True):
        for k in range(ticks):
            operator.place_object("carton", motion.at(k + 1))
            backend.send(Command.zero(backend.profile))
            backend.step()
            count = truth.juice()
            assert count is not None
            counts.append(count)
            assert count.in_carton + count.in_cup + count.spilled + count.in_flight == 40
    print(f"\ncarried: {counts[59]}; turned: {counts[119]}; 0.8 s later: {counts[-1]}")
    assert counts[59].in_carton == 40  # carried upright, nothing lost
    assert counts[-1].in_cup >= 30  # the lid's gaps are over the cup's opening
    assert counts[-1].in_carton <= 5
    backend.close()


def test_juice_needs_a_carton_and_must_fit_in_it() -> None:
    with pytest.raises(SettingsError, match="scene.juice: needs a carton"):
        load_settings(overrides={"scene.objects": {"cup": {"position": [0.8, 0.2]}}, "scene.juice": {}})
    with pytest.raises(SettingsError, match="do not fit in the carton"):
        _juice_scene(**{"scene.juice": {"particles": 2000}})
    with pytest.raises(ValueError, match="juice particles larger"):
        juice_grid(CartonModel(), 10, 0.04)


def test_the_pouring_pose_puts_the_carton_s_lowest_lid_corner_over_the_cup() -> None:
    """Independent oracle: the carton's corners, turned by the pose, against the cup's axis and rim."""
    cup_height, width, body = 0.10, 0.07, 0.165
    poses = pour_poses(cup_height, width, body)
    T_cup, T_pour = poses["cup_pour"], poses["cup_pour"] @ poses["carton_pour"]
    corners = np.array([[sx * width / 2, sy * width / 2, z] for sx in (-1, 1) for sy in (-1, 1)
                        for z in (0.0, body)])
    world = corners @ T_pour[:3, :3].T + T_pour[:3, 3]
    low = world[np.argmin(world[:, 2])]
    rim = T_cup[:3, 3] + [0.0, 0.0, cup_height]
    assert np.linalg.norm(low[:2] - rim[:2]) < 1e-9
    assert low[2] == pytest.approx(rim[2] + ABOVE, abs=1e-9)
    tilt = np.degrees(np.arccos(T_pour[2, 2]))
    assert 95 < tilt < 130  # the carton's bottom above its lid: it pours
    beside = T_cup @ poses["carton_beside"]
    assert np.allclose(beside[:3, :3], T_cup[:3, :3] @ poses["carton_beside"][:3, :3])
    assert beside[2, 2] == pytest.approx(1.0)  # upright before it tilts
    assert beside[2, 3] > rim[2]  # and wholly above the cup


def test_a_motion_ends_where_it_should_and_its_pivot_goes_straight() -> None:
    start = np.eye(4)
    end = np.eye(4)
    end[:3, :3] = Rotation.from_rotvec([0.0, 1.2, 0.4]).as_matrix()
    end[:3, 3] = [0.1, -0.2, 0.3]
    pivot = np.array([0.0, 0.0, 0.165])
    motion = Motion(start, end, 2.0, pivot)
    assert np.allclose(motion.at(0.0), start) and np.allclose(motion.at(2.0), end)
    assert np.allclose(motion.at(5.0), end)
    p0, p1 = start[:3, 3] + pivot, end[:3, :3] @ pivot + end[:3, 3]
    for t in (0.3, 0.7, 1.0, 1.6):
        T = motion.at(t)
        p = T[:3, :3] @ pivot + T[:3, 3]
        # on the segment from p0 to p1
        along = np.dot(p - p0, p1 - p0) / np.dot(p1 - p0, p1 - p0)
        assert np.linalg.norm(p - (p0 + along * (p1 - p0))) < 1e-9 and 0 <= along <= 1
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)


def test_an_arm_carrying_an_object_servos_the_object_s_frame(profile: RobotProfile, nominal: NominalModel) -> None:
    """ArmsControl with a held object gives the step of the servo on HeldObjectFeature (eq. 6-7), and none at the
    target."""
    settings = load_settings().controller.control
    arms = ArmsControl(nominal, settings)
    side = "left"
    state = nominal.state(profile.posture("ready"))
    T_tcp = state.T_world(profile.arms[side].tcp_frame)
    T_tcp_object = np.eye(4)
    T_tcp_object[:3, 3] = [0.15, 0.0, 0.013]
    target = T_tcp @ T_tcp_object
    target[:3, 3] += [0.02, -0.01, 0.03]
    hands = {s: state.T_world(profile.arms[s].tcp_frame) for s in ("left", "right")}
    forces = {s: np.zeros(3) for s in ("left", "right")}
    steps = arms.step(state, {side: target, "right": None}, hands, forces, "off", {}, held={side: T_tcp_object})
    servo = ArmServo(nominal, side, settings.arm)
    hand = FramePoseFeature(nominal, profile.arms[side].tcp_frame, servo.columns)
    expected = servo.step(state, target, T_tcp @ T_tcp_object, feature=HeldObjectFeature(hand, T_tcp_object))
    step = steps[side]
    assert step is not None
    assert np.allclose(step.qd, expected.qd, atol=1e-12)
    assert np.allclose(step.error[:3], [0.02, -0.01, 0.03], atol=1e-12)  # the object's error, not the hand's
    at_target = arms.step(state, {side: T_tcp @ T_tcp_object, "right": None}, hands, forces, "off", {},
                          held={side: T_tcp_object})[side]
    assert at_target is not None and np.allclose(at_target.qd, 0.0, atol=1e-12)


def test_the_shipped_pour_holds_its_manipulation_poses_and_they_survive_toml(tmp_path: object) -> None:
    from pathlib import Path

    taught = load_task("pour")
    assert {taught.hand("left").object, taught.hand("right").object} == {"cup", "carton"}
    for name in ("cup_pour", "carton_beside", "carton_pour"):
        T = taught.pose(name)
        assert T.shape == (4, 4) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    path = Path(str(tmp_path)) / "pour.toml"
    path.write_text(dumps(taught))
    again = build(TaughtTask, load_toml(path), source=str(path))
    for name in taught.poses:
        assert np.allclose(again.pose(name), taught.pose(name), atol=1e-12)
    with pytest.raises(SettingsError, match="no taught pose 'nowhere'"):
        taught.pose("nowhere")
