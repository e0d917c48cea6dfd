"""The arms' kinematic calibration (`dualservo calibrate arms`, model/calibration.py, calibration/arms.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dualservo.calibration.arm_fit import ArmModelFit, BallView, fit_arms
from dualservo.calibration.arms import collect_arm_views
from dualservo.errors import DualservoError, ModelError, SettingsError
from dualservo.geometry import rotation_angle
from dualservo.model import ArmCalibration, ArmKinematics, NominalModel
from dualservo.perception import HeadEyeModel
from dualservo.robot import SIDES, RobotProfile, Side, load_profile
from dualservo.sim import SimBackend, SimTruth
from tests.conftest import settings


def _drawn(profile: RobotProfile, rng: np.random.Generator, joint_deg: float = 1.0, shift_mm: float = 2.0,
           ball_mm: float = 1.0) -> ArmCalibration:
    """A random arm calibration: offsets and shifts of the given standard deviations."""
    arms = {}
    for side in SIDES:
        arm = profile.arms[side]
        arms[side] = ArmKinematics({j: float(rng.normal(0, joint_deg)) for j in arm.joints},
                                   {j: tuple(rng.normal(0, shift_mm, 3)) for j in arm.joints},
                                   {f: tuple(rng.normal(0, ball_mm, 3)) for f in arm.marker_frames})
    return ArmCalibration(profile.name, arms["left"], arms["right"])


def _near(profile: RobotProfile, nominal: NominalModel, side: Side, rng: np.random.Generator, spread: float = 0.35,
          ) -> np.ndarray:
    """A joint vector with one arm within ``spread`` [rad] of the ready posture (inside its limits)."""
    q = profile.posture("ready")
    columns = profile.index(profile.arms[side].joints)
    q[columns] = np.clip(q[columns] + rng.uniform(-spread, spread, columns.size), nominal.lower[columns] + 0.05,
                         nominal.upper[columns] - 0.05)
    return q


@pytest.mark.parametrize("robot", ["armar3", "pr2"])
def test_a_joint_offset_is_the_reading_plus_the_offset(robot: str) -> None:
    """Folded into the joint's placement, an offset gives at the reading q what the description gives at q plus
    the offset (oracle: the uncalibrated model at the shifted angles), for every frame of the arm."""
    profile = load_profile(robot)
    rng = np.random.default_rng(3)
    offsets = {side: {j: float(rng.normal(0, 2.0)) for j in profile.arms[side].joints} for side in SIDES}
    calibration = ArmCalibration(profile.name, ArmKinematics(offsets["left"]), ArmKinematics(offsets["right"]))
    plain, calibrated = NominalModel(profile), NominalModel(profile, calibration)
    for _ in range(5):
        q = profile.posture("ready")
        for side in SIDES:
            q[profile.index(profile.arms[side].joints)] += rng.uniform(-0.5, 0.5, len(profile.arms[side].joints))
        shifted = q.copy()
        for side in SIDES:
            for joint, degrees in offsets[side].items():
                shifted[profile.index([joint])[0]] += np.radians(degrees)
        for side in SIDES:
            for frame in (profile.arms[side].tcp_frame, *profile.arms[side].marker_frames):
                np.testing.assert_allclose(calibrated.state(q).T_world(frame), plain.state(shifted).T_world(frame),
                                           atol=1e-12)


def test_shifts_move_a_joints_origin_in_its_parent_and_a_ball_on_its_link() -> None:
    """A joint's shift moves its origin by the shift in the parent joint's axes; a ball's by the shift in its
    link's axes; frames before the shifted joint stay where they were."""
    profile = load_profile("armar3")
    arm = profile.arms["left"]
    joint, ball = arm.joints[3], arm.marker_frames[1]
    calibration = ArmCalibration(profile.name, ArmKinematics({}, {joint: (1.0, -2.0, 3.0)}, {ball: (0.5, 0.0, -1.0)}))
    plain, calibrated = NominalModel(profile), NominalModel(profile, calibration)
    q = profile.posture("ready")
    model, data = plain.model, plain.model.createData()
    pin.framesForwardKinematics(model, data, q)
    moved = calibrated.model.createData()
    pin.framesForwardKinematics(calibrated.model, moved, q)
    j = model.getJointId(joint)
    parent = model.parents[j]
    np.testing.assert_allclose(moved.oMi[j].translation - data.oMi[j].translation,
                               data.oMi[parent].rotation @ np.array([1.0, -2.0, 3.0]) * 1e-3, atol=1e-12)
    np.testing.assert_allclose(moved.oMi[parent].homogeneous, data.oMi[parent].homogeneous, atol=1e-12)
    b = plain.frame_id(ball)
    carrier = model.frames[b].parentJoint
    expected = moved.oMi[carrier].act(model.frames[b].placement.translation + np.array([0.5, 0.0, -1.0]) * 1e-3)
    np.testing.assert_allclose(calibrated.state(q).T_world(ball)[:3, 3], expected, atol=1e-12)


def test_the_fit_recovers_a_known_arm() -> None:
    """Balls of a robot with known errors (joint offsets 1 deg, joint shifts 2 mm, ball shifts 1 mm), measured with
    1 mm noise in 24 configurations of each arm: in 20 others the fitted model puts the TCP where the known robot
    has it (oracle: that robot's model) within 2 mm, with a median below one ball's noise (1 mm), where the
    description is off by five times that or more. (A ball's shift and the last links' trade off against each other
    within their priors: the TCP is not known better than the balls.)"""
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    rng = np.random.default_rng(11)
    truth = NominalModel(profile, _drawn(profile, rng))
    base = profile.base_frame
    views = {}
    for side in SIDES:
        views[side] = []
        for _ in range(24):
            q = _near(profile, plain, side, rng)
            balls = np.array([truth.state(q).T(base, f)[:3, 3] for f in profile.arms[side].marker_frames])
            views[side].append(BallView(q, balls + rng.normal(0, 1e-3, balls.shape)))
    fitted = NominalModel(profile, fit_arms(plain, views))
    for side in SIDES:
        errors, before = [], []
        for _ in range(20):
            q = _near(profile, plain, side, rng)
            tcp = truth.state(q).T(base, profile.arms[side].tcp_frame)[:3, 3]
            errors.append(np.linalg.norm(fitted.state(q).T(base, profile.arms[side].tcp_frame)[:3, 3] - tcp) * 1e3)
            before.append(np.linalg.norm(plain.state(q).T(base, profile.arms[side].tcp_frame)[:3, 3] - tcp) * 1e3)
        print(f"\n{side}: TCP error with the fit median {np.median(errors):.2f} max {max(errors):.2f} mm; "
              f"the description's median {np.median(before):.1f} mm")
        assert np.median(before) > 5 * np.median(errors)
        assert np.median(errors) <= 1.0
        assert max(errors) <= 2.0


def test_a_still_wrist_sensor_reads_the_hands_weight_as_the_fit_predicts_it() -> None:
    """Oracle: MuJoCo's force sensor on the true robot, the gap off (no noise, no offsets). Held still in the start
    posture and in three calibration configurations, each of ARMAR-III's wrist sensors reads as its mean force what
    the fit's model (the description's hand below the sensor, 6.4 N, turned into the sensor's axes by forward
    kinematics, no bias) predicts, within 0.02 N. (PR2's sensor reads its hand's weight 7 % lighter: its
    description's palm link hangs on the wrist roll joint with the roll link above the sensor; the fit takes the
    weight as a parameter.)"""
    from dualservo.calibration.arms import near_configuration
    from dualservo.calibration.collect import move_arm, still_view

    profile = load_profile("armar3")
    plain = NominalModel(profile)
    rng = np.random.default_rng(4)
    with SimBackend(settings(seed=0, **{"scene.objects": {}, "sim.gap.preset": "off"}), profile) as backend:
        start = np.array(backend.read().q)
        for k in range(4):
            for side in SIDES:
                if k:
                    columns = profile.index(profile.arms[side].joints)
                    assert move_arm(backend, side, near_configuration(plain, side, start[columns], rng))
            _, q, forces = still_view(backend)
            for side in SIDES:
                fit = ArmModelFit(plain, side)
                predicted = fit.force(np.zeros(fit.sigma.size), q)
                assert 6.3 <= np.linalg.norm(predicted) <= 6.5
                np.testing.assert_allclose(forces[side], predicted, atol=0.02)


def test_the_hands_weight_on_the_wrist_sensor_pins_the_hands_orientation() -> None:
    """A turn of the balls on the hand about the last joint's axis looks to the eyes like that joint's offset;
    the wrist sensor, held still, reads the hand's weight in its own axes, which turn with the joint, not with the
    balls. Six robots with known errors (as above; the balls measured with 0.3 mm noise, each sensor with a 2 N
    bias and 0.04 N noise, each hand up to 10 % off its description's weight), 24 configurations of each arm: in
    20 new ones the TCP's orientation against the known robot's (oracle), per arm's median, is over the 12 arms
    median 0.29 deg and at worst 0.61 deg with the weight, 0.45 and 2.03 deg from the balls alone; the position
    no worse (0.80 against 0.91 mm). (PR2 on the same draws, not in the test: 0.14 / 0.40 against 0.50 / 1.04 deg.)"""
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    base = profile.base_frame
    turned: dict[str, list[float]] = {"balls": [], "weight": []}
    moved: dict[str, list[float]] = {"balls": [], "weight": []}
    for seed in range(20, 26):
        rng = np.random.default_rng(seed)
        truth = NominalModel(profile, _drawn(profile, rng))
        views: dict[Side, list[BallView]] = {}
        for side in SIDES:
            arm = profile.arms[side]
            weight, bias = ArmModelFit(plain, side).weight * rng.uniform(0.9, 1.1), rng.normal(0, 2.0, 3)
            views[side] = []
            for _ in range(24):
                q = _near(profile, plain, side, rng)
                state = truth.state(q)
                balls = np.array([state.T(base, f)[:3, 3] for f in arm.marker_frames]) + rng.normal(0, 3e-4, (3, 3))
                force = state.T_world(arm.ft_frame)[:3, :3][2] * weight + bias + rng.normal(0, 0.04, 3)
                views[side].append(BallView(q, balls, force))
        for name in turned:
            used = views if name == "weight" else {s: [BallView(v.q, v.balls) for v in views[s]] for s in SIDES}
            fitted = NominalModel(profile, fit_arms(plain, used))
            for side in SIDES:
                tcp, check = profile.arms[side].tcp_frame, np.random.default_rng(5)
                angles, distances = [], []
                for _ in range(20):
                    q = _near(profile, plain, side, check)
                    T_true, T_fit = truth.state(q).T(base, tcp), fitted.state(q).T(base, tcp)
                    angles.append(np.degrees(rotation_angle(T_fit[:3, :3], T_true[:3, :3])))
                    distances.append(np.linalg.norm(T_fit[:3, 3] - T_true[:3, 3]) * 1e3)
                turned[name].append(float(np.median(angles)))
                moved[name].append(float(np.median(distances)))
    for name in turned:
        print(f"\n{name}: orientation median {np.median(turned[name]):.2f} deg, worst arm {max(turned[name]):.2f} "
              f"deg; position median {np.median(moved[name]):.2f} mm")
    assert np.median(turned["weight"]) <= 0.75 * np.median(turned["balls"])
    assert max(turned["weight"]) <= 0.5 * max(turned["balls"])
    assert np.median(moved["weight"]) <= np.median(moved["balls"]) + 0.2


def test_a_view_in_which_something_touches_the_hand_is_left_out() -> None:
    """A finger resting on something lighter than the moves' guard feels (8 N) reads on the wrist sensor as a
    force the hand's weight does not explain (robot 58381's left arm: 3.3 N in one of 26 views; with it the
    fit's balls' RMS was 0.84 mm, without 0.41). Known arm as above, every view's force its weight, one with 3 N
    more: exactly that one is left out, and the fit is the one without it (within 1e-6 of every parameter)."""
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    rng = np.random.default_rng(13)
    truth = NominalModel(profile, _drawn(profile, rng))
    arm, base = profile.arms["left"], profile.base_frame
    weight = ArmModelFit(plain, "left").weight
    views = []
    for k in range(24):
        q = _near(profile, plain, "left", rng)
        state = truth.state(q)
        balls = np.array([state.T(base, f)[:3, 3] for f in arm.marker_frames]) + rng.normal(0, 3e-4, (3, 3))
        touch = np.array([-1.0, 2.0, 2.0]) if k == 7 else np.zeros(3)
        views.append(BallView(q, balls, state.T_world(arm.ft_frame)[:3, :3][2] * weight + touch
                              + rng.normal(0, 0.04, 3)))
    fit = ArmModelFit(plain, "left")
    x, kept = fit.fit(views)
    assert [any(v is w for w in kept) for v in views] == [k != 7 for k in range(24)]
    clean, _ = fit.fit(views[:7] + views[8:])
    np.testing.assert_allclose(x, clean, atol=1e-6)


def test_a_wrist_sensor_that_reads_nothing_or_nan_leaves_the_fit_to_the_balls() -> None:
    """A robot whose wrist sensor reads zeros (none fitted) or NaN (a broken reading) in every still view: the arm's
    kinematics are the balls' alone (oracle: the same views without forces; zeros fit a weightless hand, which tells
    the fit nothing), every view kept, no error from deep inside."""
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    rng = np.random.default_rng(14)
    truth = NominalModel(profile, _drawn(profile, rng))
    arm, base = profile.arms["left"], profile.base_frame
    views = []
    for _ in range(16):
        q = _near(profile, plain, "left", rng)
        views.append(BallView(q, np.array([truth.state(q).T(base, f)[:3, 3] for f in arm.marker_frames])
                              + rng.normal(0, 3e-4, (3, 3))))
    fit = ArmModelFit(plain, "left")
    alone, _ = fit.fit(views)
    for reading in (np.zeros(3), np.full(3, np.nan)):
        x, kept = fit.fit([BallView(v.q, v.balls, reading) for v in views])
        assert len(kept) == len(views)
        np.testing.assert_allclose(x[:-4], alone[:-4], atol=1e-6)  # the weight and the bias last


def test_views_of_an_arm_pressed_against_something_do_not_pull_the_fit() -> None:
    """As above, the left arm, with 8 of 32 configurations in which it was pressed against something: a joint's
    link stands 8-15 deg from where its motor's encoder reads (the balls are the known robot's at that angle).
    The first fit is robust, so those views, and only those, are left out (a plain least squares first fit, pulled
    by them, misses some of the others by more than 5 mm), and the TCP comes out within 2 mm at the median (oracle:
    the known robot's model)."""
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    rng = np.random.default_rng(12)
    truth = NominalModel(profile, _drawn(profile, rng))
    base, arm = profile.base_frame, profile.arms["left"]
    columns = profile.index(arm.joints)
    views, pressed = [], []
    for k in range(32):
        q = _near(profile, plain, "left", rng)
        true_q = q.copy()
        if k % 4 == 0:
            true_q[columns[rng.integers(0, 4)]] += np.radians(rng.uniform(8.0, 15.0)) * rng.choice([-1.0, 1.0])
        balls = np.array([truth.state(true_q).T(base, f)[:3, 3] for f in arm.marker_frames])
        views.append(BallView(q, balls + rng.normal(0, 1e-3, balls.shape)))
        pressed.append(k % 4 == 0)
    fit = ArmModelFit(plain, "left")
    x, kept = fit.fit(views)
    assert [not any(v is w for w in kept) for v in views] == pressed
    fitted = NominalModel(profile, fit_arms(plain, {"left": views}))
    errors = []
    for _ in range(20):
        q = _near(profile, plain, "left", rng)
        tcp = truth.state(q).T(base, arm.tcp_frame)[:3, 3]
        errors.append(np.linalg.norm(fitted.state(q).T(base, arm.tcp_frame)[:3, 3] - tcp) * 1e3)
    assert np.median(errors) <= 2.0


def test_too_few_views_and_a_wrong_robot_are_refused(tmp_path: Path) -> None:
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    q = profile.posture("ready")
    view = BallView(q, np.array([plain.state(q).T(profile.base_frame, f)[:3, 3]
                                 for f in profile.arms["left"].marker_frames]))
    with pytest.raises(DualservoError, match="configurations seen; a calibration needs at least"):
        fit_arms(plain, {"left": [view] * 3})
    rng = np.random.default_rng(2)  # balls 1 cm off at random in every view: no kinematic model explains them
    views = []
    for _ in range(12):
        q = _near(profile, plain, "left", rng)
        balls = np.array([plain.state(q).T(profile.base_frame, f)[:3, 3] for f in profile.arms["left"].marker_frames])
        views.append(BallView(q, balls + rng.normal(0, 0.01, balls.shape)))
    with pytest.raises(DualservoError, match="configurations fit the arm's model within 5 mm"):
        fit_arms(plain, {"left": views})
    path = ArmCalibration("pr2").save(tmp_path / "pr2.toml")
    with pytest.raises(ModelError, match="the arm calibration is of pr2, not of armar3"):
        NominalModel(profile, ArmCalibration.load(path))
    with pytest.raises(DualservoError, match="description's model, not on a calibrated one"):
        ArmModelFit(NominalModel(profile, ArmCalibration("armar3")), "left")
    with pytest.raises(ModelError, match="elbow_r is not a joint of the left arm"):
        NominalModel(profile, ArmCalibration("armar3", ArmKinematics({"elbow_r": 1.0})))
    bad = tmp_path / "bad.toml"
    bad.write_text('robot = "armar3"\n[left.joint_offsets_deg]\nelbow_l = "one"\n')
    with pytest.raises(SettingsError, match="bad.toml"):
        ArmCalibration.load(bad)


def test_a_calibration_file_reads_back(tmp_path: Path) -> None:
    profile = load_profile("armar3")
    calibration = _drawn(profile, np.random.default_rng(5))
    assert ArmCalibration.load(calibration.save(tmp_path / "arms.toml")) == calibration


@pytest.mark.slow
def test_the_robot_calibrates_its_arms_with_its_own_eyes() -> None:
    """`calibrate arms`'s procedure on a drawn robot (the default gap, nothing on the counter), 24 configurations
    of each arm: in 8 new ones the calibrated model puts the TCP within 1.2 mm of the true one (median; 0.56 / 0.65
    mm measured, 1.5 / 0.9 mm before the hand's weight went into the fit), where the description is off by four
    times that or more (about 11 mm; simulator truth). What is left is the eyes': the balls are triangulated to about
    a millimetre."""
    profile = load_profile("armar3")
    plain = NominalModel(profile)
    rng = np.random.default_rng(3)
    with SimBackend(settings(seed=3, **{"scene.objects": {}}), profile) as backend:
        views = {side: collect_arm_views(backend, plain, HeadEyeModel(plain), backend.settings.perception, side, 24,
                                         rng) for side in SIDES}
        assert all(len(v) >= 18 for v in views.values())  # nearly every configuration shows all three balls
        calibrated = NominalModel(profile, fit_arms(plain, views))
        truth = SimTruth(backend)
        from dualservo.calibration.collect import move_arm

        for side in SIDES:
            arm, columns = profile.arms[side], profile.index(profile.arms[side].joints)
            start = np.array(backend.read().q)[columns]
            errors, before = [], []
            for _ in range(8):
                move_arm(backend, side, np.clip(start + rng.uniform(-0.3, 0.3, columns.size),
                                                plain.lower[columns] + 0.1, plain.upper[columns] - 0.1))
                q, true = backend.read().q, truth.T_platform(arm.tcp_frame)[:3, 3]
                errors.append(np.linalg.norm(calibrated.state(q).T(profile.base_frame, arm.tcp_frame)[:3, 3] - true))
                before.append(np.linalg.norm(plain.state(q).T(profile.base_frame, arm.tcp_frame)[:3, 3] - true))
            print(f"\n{side}: calibrated {np.median(errors) * 1e3:.2f} mm median, max {max(errors) * 1e3:.2f}; "
                  f"the description {np.median(before) * 1e3:.1f} mm")
            assert np.median(errors) <= 1.2e-3
            assert np.median(before) >= 4 * np.median(errors)


def test_a_guarded_move_backs_off_where_the_hand_meets_the_counter() -> None:
    """Oracle: simulator truth's contact force on the hand. The encoders read the motors, so a hand pressed
    into the counter reads where it was sent; the wrist sensor is what tells. PR2 (robot seed 0, whose left hand
    starts near the counter) is sent to two calibration configurations: the first it reaches untouched, on the
    way to the second the hand touches the counter (true contact force; at 0.4 m/s, about 70 N on impact), the
    guarded move stops and goes back, off the counter within 0.1 s, and unguarded the same move ends pressing it harder
    than the force safety's threshold."""
    from dualservo.calibration.arms import near_configuration
    from dualservo.calibration.collect import move_arm
    from dualservo.control.settings import ForceSettings

    profile = load_profile("pr2")
    plain = NominalModel(profile)
    columns = profile.index(profile.arms["left"].joints)
    force = ForceSettings()
    with SimBackend(settings(seed=0, robot="pr2", **{"scene.objects": {}}), profile) as backend:
        truth = SimTruth(backend)
        contact: list[float] = []  # [N] truth's contact force on the hand after every step
        step = backend.step

        def stepped() -> None:
            step()
            contact.append(truth.hand_contact_force("left"))

        backend.step = stepped  # type: ignore[method-assign]
        rng = np.random.default_rng(0)
        start = np.array(backend.read().q)[columns]
        free, blocked = (near_configuration(plain, "left", start, rng) for _ in range(2))
        assert move_arm(backend, "left", free, watch=(plain, force))
        assert max(contact) < 1.0  # no false alarm on the way
        here = np.array(backend.read().q)[columns]
        contact.clear()
        assert not move_arm(backend, "left", blocked, watch=(plain, force))
        in_contact = int(np.sum(np.array(contact) > 0.0))
        print(f"\nthe guarded move: {in_contact} ticks in contact, at most {max(contact):.0f} N")
        assert 1 <= in_contact <= 10  # it did touch, and was off the counter again within 0.1 s
        assert np.abs(np.array(backend.read().q)[columns] - here).max() < 2e-3  # back where the move started
        assert contact[-1] < 1.0
        contact.clear()
        move_arm(backend, "left", blocked)  # unguarded
        assert contact[-1] > force.safety_threshold


def test_balls_are_found_on_an_arm_centimetres_off_its_description() -> None:
    """Oracle: simulator truth's ball centres. Arms drawn far beyond the default gap (6 deg per joint, 10 mm per
    link) put each hand several centimetres from where the description says; the calibration still finds all
    three balls (the marker near the prediction, the others by their pattern from it) and triangulates each within
    3 mm of its true centre. (Until 2026-12-25 every ball was looked for within 4 cm of the description's
    prediction: on the `large` gap 5 of 50 robots kept 2-4 of 30 configurations and could not be calibrated.)"""
    import dataclasses

    from dualservo.calibration.arms import seen_balls
    from dualservo.calibration.collect import move_head
    from dualservo.gaze.ik import FixationIK
    from dualservo.objects import ObjectCatalog
    from dualservo.perception import Perception

    profile = load_profile("armar3")
    plain = NominalModel(profile)
    head = profile.index(profile.head.joints)
    gap = {"sim.gap.arm_joint_offset_deg": 6.0, "sim.gap.link_length_mm": 10.0}
    with SimBackend(settings(seed=3, **{"scene.objects": {}, **gap}), profile) as backend:
        truth, head_eye = SimTruth(backend), HeadEyeModel(plain)
        perception = Perception(plain, dataclasses.replace(backend.settings.perception, hand_orientation="vision",
                                                           focus=False), ObjectCatalog(), head_eye)
        ik = FixationIK(plain, head_eye)
        off = []
        for side in SIDES:
            frames = profile.arms[side].marker_frames
            q = np.array(backend.read().q)
            predicted = np.array([plain.state(q).T(profile.base_frame, f)[:3, 3] for f in frames])
            centre = np.mean([plain.state(q).T_world(f)[:3, 3] for f in frames], axis=0)
            move_head(backend, plain.clip(ik.solve(q, centre).q)[head])
            view = seen_balls(perception, plain, side, backend)
            true = np.array([truth.T_platform(f)[:3, 3] for f in frames])
            off.append(float(np.linalg.norm(predicted[0] - true[0])))
            assert view is not None, f"{side}: the balls were not found ({off[-1] * 1e3:.0f} mm off the description)"
            errors = np.linalg.norm(view.balls - true, axis=1)
            print(f"\n{side}: the description {off[-1] * 1e3:.0f} mm off; balls seen within "
                  f"{errors.max() * 1e3:.1f} mm of the truth")
            assert errors.max() <= 3e-3
        assert max(off) > 0.04  # beyond the old 4 cm search: the test would fail on it
