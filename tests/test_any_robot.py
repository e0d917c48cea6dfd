"""What a second robot needed (issue 15): a pan-tilt head's fixation, acceleration limits, a rectangular
footprint, prismatic postures, a counter edge seen past an arm, where a robot is taught, its wok end to end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualservo.experiments.scenarios import SCENARIOS
from dualservo.gaze import FixationIK
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeModel
from dualservo.perception.table import _edge_line, _fit
from dualservo.robot import SIDES, Command, RobotProfile, load_profile
from dualservo.robot.profile import PlatformProfile
from dualservo.safety.guard import CommandGuard
from dualservo.safety.settings import SafetySettings
from dualservo.tasks.reach import ArmReach


@pytest.fixture(scope="module")
def pr2() -> tuple[RobotProfile, NominalModel]:
    profile = load_profile("pr2")
    return profile, NominalModel(profile)


def test_a_pan_tilt_head_centres_a_point_between_its_cameras(pr2: tuple[RobotProfile, NominalModel],
                                                            nominal: NominalModel) -> None:
    """PR2's cameras turn together: the point lands symmetric about both image centres (its disparity split),
    and the reported miss is the pair's mean image's. ARMAR-III's eyes verge and centre it in each image."""
    profile, model = pr2
    ik = FixationIK(model, HeadEyeModel(model), jacobian="analytic")
    assert not ik.verges and FixationIK(nominal, HeadEyeModel(nominal)).verges
    for target in ((0.6, 0.2, 0.95), (0.7, -0.3, 1.0), (0.55, 0.0, 0.9)):
        fixation = ik.solve(profile.posture("ready"), np.array(target))
        stereo = ik.head_eye.stereo(model.state(fixation.q))
        uv = {side: stereo.camera(side).project(np.array([target]))[0] - stereo.camera(side).K[:2, 2]
              for side in SIDES}
        mean = (uv["left"] + uv["right"]) / 2
        assert np.max(np.abs(mean)) < 0.5 and fixation.residual_px < 0.5  # [px]
        disparity = uv["left"][0] - uv["right"][0]
        assert disparity > 10.0  # [px] (9 cm apart, f = 320 px, 0.6-0.8 m): no head centres it in both


def test_acceleration_limits_bound_each_ticks_change_and_keep_its_direction(pr2: tuple[RobotProfile,
                                                                                      NominalModel]) -> None:
    profile, model = pr2
    guard = CommandGuard(profile, model.lower, model.upper, SafetySettings())
    period, rng = 0.01, np.random.default_rng(15)
    limit = math.radians(profile.arms["left"].max_acceleration_deg) * period  # [rad/s] per tick
    twist_step = profile.platform.max_twist_rate * period
    q = profile.posture("ready")
    zero = Command.zero(profile)
    n = len(profile.arms["left"].joints)
    previous_arm, previous_twist = np.zeros(n), np.zeros(3)
    for _ in range(100):
        asked = rng.uniform(-1, 1, n) * profile.arm_max_velocity("left") * 0.5
        twist = rng.uniform(-1, 1, 3) * profile.platform.max_twist * 0.5
        command = Command(arms={"left": asked, "right": np.zeros(n)}, head=zero.head, hip=zero.hip,
                          platform_twist=twist, hands=zero.hands)
        sent = guard.apply(command, q, period=period)
        change = sent.arms["left"] - previous_arm
        assert np.max(np.abs(change)) <= limit + 1e-12
        wanted = asked - previous_arm
        cosine = change @ wanted / (np.linalg.norm(change) * np.linalg.norm(wanted))
        assert cosine > 1 - 1e-9  # scaled as a whole: the direction it was asked to change in
        assert np.all(np.abs(np.asarray(sent.platform_twist) - previous_twist) <= twist_step + 1e-12)
        previous_arm, previous_twist = np.asarray(sent.arms["left"]), np.asarray(sent.platform_twist)
    steady = Command(arms={"left": np.full(n, 0.1), "right": np.zeros(n)}, head=zero.head, hip=zero.hip,
                     platform_twist=np.array([0.1, 0.0, 0.0]), hands=zero.hands)
    for _ in range(200):  # ramped up to it, a steady command leaves as it is (and is not counted as limited)
        sent = guard.apply(steady, q, period=period)
    limited = guard.report.ticks_limited
    assert guard.apply(steady, q, period=period) is steady and guard.report.ticks_limited == limited
    stop = guard.apply(Command.zero(profile), q, period=None)  # a hold: at once, not ramped down
    assert not np.any(stop.arms["left"]) and not np.any(stop.platform_twist)


def test_a_rectangular_footprint_reaches_as_far_as_its_farthest_corner() -> None:
    """The support of a rectangle in a direction: the largest projection of its corners (an independent sum)."""
    platform = PlatformProfile(("x", "y", "yaw"), footprint=(0.334, 0.2))
    corners = np.array([[sx * 0.334, sy * 0.2] for sx in (-1, 1) for sy in (-1, 1)])
    for angle in np.linspace(-math.pi, math.pi, 37):
        direction = np.array([math.cos(angle), math.sin(angle)])
        assert platform.extent(angle) == pytest.approx(float(np.max(corners @ direction)), abs=1e-12)
    assert PlatformProfile(("x", "y", "yaw"), radius=0.32).extent(1.0) == 0.32  # no footprint: the circle


def test_a_prismatic_joint_takes_metres_in_a_posture(pr2: tuple[RobotProfile, NominalModel]) -> None:
    profile, _ = pr2
    assert {"torso_lift_joint", "base_x", "base_y"} <= profile.prismatic
    assert profile.posture("ready")[profile.index(["torso_lift_joint"])[0]] == pytest.approx(0.2)
    assert profile.posture("ready")[profile.index(["head_tilt_joint"])[0]] == pytest.approx(math.radians(40.0))


def test_the_counter_edge_is_found_past_an_arm_before_it() -> None:
    """Edge pixels on a line, a third of them replaced by a hand's outline 20-60 px above: the line within
    0.3 px and 0.1 deg; with no hand, exactly the Huber fit (what ARMAR-III's runs have always used)."""
    x = np.arange(4.0, 636.0, 4.0)
    edge = np.column_stack((x, 300.0 + 0.12 * x))
    clean = _edge_line(edge, 25)
    assert clean is not None
    np.testing.assert_array_equal(clean[0], _fit(edge)[0])
    occluded = edge.copy()
    hand = (x > 380) & (x < 600)
    occluded[hand, 1] -= 20.0 + 40.0 * np.sin((x[hand] - 380) / 220 * math.pi)
    assert np.mean(hand) > 0.3
    line = _edge_line(occluded, 25)
    assert line is not None
    (vx, vy), origin = line
    assert abs(math.degrees(math.atan2(vy, vx)) - math.degrees(math.atan2(0.12, 1.0))) < 0.1
    assert abs(origin[1] - (300.0 + 0.12 * origin[0])) < 0.3
    huber = _fit(occluded)[0]
    assert abs(math.degrees(math.atan2(huber[1], huber[0]) - math.atan2(0.12, 1.0))) > 1.0  # what it fixes


TEACHING_MARGIN_DEG = 15.0  # [deg] every arm joint this far inside its limits, room for the run's jitter


def test_each_robot_is_taught_where_its_arms_reach_the_designed_poses(nominal: NominalModel) -> None:
    """ARMAR-III where it always stood (0.05 m); PR2 farther back (its larger footprint), and from there its
    nominal IK reaches every designed wok pose with 15 deg joint margins."""
    from dualservo.controller_settings import ControllerSettings
    from dualservo.experiments.wok import WOK_AT
    from dualservo.geometry import planar_pose
    from dualservo.sim.settings import CounterSettings

    wok = SCENARIOS["wok"]
    assert wok.teaching_scene(nominal.profile)["scene.robot.pose"] == [0.05, 0.0, 0.0]
    pr2 = load_profile("pr2")
    x = wok.teaching_scene(pr2)["scene.robot.pose"][0]
    assert x < 0.05 - (pr2.platform.radius - nominal.profile.platform.radius) + 1e-9
    model = NominalModel(pr2)
    _, design = wok.teaching_design(ControllerSettings(), pr2)
    T_platform_wok = np.linalg.inv(planar_pose(x, 0.0, 0.0)) @ planar_pose(*WOK_AT, 0.0, CounterSettings().height)
    for side in SIDES:
        arm = ArmReach(model, side, TEACHING_MARGIN_DEG)
        for T in design[side]:
            assert arm.solve(T_platform_wok @ T, pr2.posture("ready")).within(0.002, math.radians(1.0))


@pytest.mark.slow
def test_pr2_grasps_and_lifts_the_wok_it_was_taught_on() -> None:
    """The whole wok on PR2, end to end from pixels (dev seed 0, taught on the robot first): both handles held,
    lifted at least 8 cm, not tilted."""
    from dualservo.evaluation.spec import TrialSpec
    from dualservo.evaluation.trial import run_trial

    result = run_trial(TrialSpec("wok", 0, robot="pr2", teach=True))
    metrics = result["metrics"]
    assert metrics["success"], metrics["failure"]
    assert all(held["fingers"] and held["thumb"] for held in metrics["handles_held"].values())
    assert metrics["lift_height_mm"] >= 80.0
    for errors in metrics["grasp_error"].values():  # where the error comes from (each figure rounded to 1 um)
        assert errors["taught_mm"] <= errors["servo_mm"] + errors["estimate_mm"] + 0.002
        assert errors["teaching_mm"] < 10.0 and 0.0 < errors["sag_mm"] < 15.0


@pytest.mark.parametrize("robot", ["armar3", "pr2"])
def test_at_each_designed_wok_grasp_the_arms_stay_clear_of_the_counter(robot: str) -> None:
    """Each robot's nominal IK at its designed wok grasps (the hands open), placed in the gap-free simulation where
    it is taught: the jaws 1 cm or more from the counter, every other arm link 3 cm, by MuJoCo's geom distance (PR2's
    level hand put its forearm 1 cm from the counter's edge, 4 mm for its lower jaw; its handle pitch keeps them
    clear)."""
    import mujoco

    from dualservo.controller_settings import ControllerSettings
    from dualservo.experiments.wok import WOK_AT
    from dualservo.geometry import planar_pose
    from dualservo.settings import load_settings
    from dualservo.sim import SimBackend
    from dualservo.sim.operator import SimOperator

    profile = load_profile(robot)
    wok = SCENARIOS["wok"]
    scene = wok.teaching_scene(profile)
    settings = load_settings(overrides={**scene, "robot": robot, "sim.gap.preset": "off", "scene.objects": {}})
    with SimBackend(settings) as backend:
        model = NominalModel(backend.profile)
        q = profile.posture("ready")
        platform = profile.index(profile.platform.joints)
        q[platform] = backend.read().q[platform]
        T_platform_wok = (np.linalg.inv(planar_pose(scene["scene.robot.pose"][0], 0.0, 0.0))
                          @ planar_pose(*WOK_AT, 0.0, settings.scene.counter.height))
        _, design = wok.teaching_design(ControllerSettings(), profile)
        for side in SIDES:
            arm = ArmReach(model, side, 5.0, iterations=200)
            assert arm.solve(T_platform_wok @ design[side][1], q).within(0.002, math.radians(1.0))
            q[arm.columns] = arm.state.q[arm.columns]
            hand = profile.index(profile.arms[side].hand_joints)
            q[hand] = np.radians(profile.arms[side].hand_open_deg)
        SimOperator(backend).place_robot(q)
        m, d = backend.model, backend.data
        mujoco.mj_forward(m, d)
        counter = [m.geom(name).id for name in ("counter_top", "counter_cabinet")]
        arm_links = {link for side in SIDES for link in _arm_links(m, profile, side)}
        clearance: dict[str, float] = {}
        for g in range(m.ngeom):
            if m.geom_bodyid[g] in arm_links and m.geom_contype[g] | m.geom_conaffinity[g]:
                body = m.body(m.geom_bodyid[g]).name
                nearest = min(mujoco.mj_geomDistance(m, d, g, c, 0.2, None) for c in counter)
                clearance[body] = min(clearance.get(body, np.inf), nearest)
    jaws = {link for side in SIDES for links in profile.arms[side].jaw_links for link in links}
    close = {body: round(value * 1e3, 1) for body, value in clearance.items()
             if value < (0.01 if body in jaws else 0.03)}
    assert not close, f"{robot}: links nearer the counter [mm] than 10 (jaws) or 30 (the rest): {close}"


def _arm_links(m: object, profile: RobotProfile, side: str) -> set[int]:
    """Bodies of one arm in the simulation: the first arm joint's body and all below it."""
    import mujoco

    assert isinstance(m, mujoco.MjModel)
    root = m.jnt_bodyid[m.joint(profile.arms[side].joints[0]).id]
    links = {int(root)}
    for body in range(m.nbody):
        parent = body
        while parent > 0 and parent not in links:
            parent = int(m.body_parentid[parent])
        if parent in links:
            links.add(body)
    return links


def test_a_prismatic_hip_is_limited_in_metres_per_second(pr2: tuple[RobotProfile, NominalModel]) -> None:
    """PR2's torso lift at the URDF's 0.013 m/s; ARMAR-III's turning hip joints at their deg/s, in rad/s."""
    profile, _ = pr2
    assert profile.hip.joints == ("torso_lift_joint",) and "torso_lift_joint" in profile.prismatic
    assert np.allclose(profile.hip_max_velocity, [0.013])
    armar = load_profile("armar3")
    assert np.allclose(armar.hip_max_velocity, np.radians(armar.hip.max_velocity_deg))
