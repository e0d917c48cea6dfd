"""The servo laws against their own definitions, on the nominal model (independent of the simulator)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from dualservo.control import (
    ArmServo,
    ArmServoSettings,
    ExternalForce,
    ForceSettings,
    FramePoseFeature,
    GainSchedule,
    HeldObjectFeature,
    PlatformServo,
    PlatformServoSettings,
    SingularDamping,
    internal_offsets,
    kernel,
    safety_response,
    smooth_saturate,
    solve,
    velocity_bounds,
)
from dualservo.geometry import pose_error
from dualservo.model import KinematicState, NominalModel
from dualservo.robot import RobotProfile
from dualservo.tasks.coupled import minimum_jerk, virtual_frame
from dualservo.tasks.poses import HandPoses, RelativePose, TaughtTask

DT = 0.01


def _integrate(servo: ArmServo, nominal: NominalModel, q: np.ndarray, target: np.ndarray, seconds: float,
               velocity: np.ndarray | None = None) -> tuple[np.ndarray, list, list[np.ndarray]]:
    """Closed loop on the nominal model itself (the law's own plant): q += qd dt."""
    frame = nominal.profile.arms[servo.side].tcp_frame
    state = nominal.state(q)
    steps, history = [], []
    for k in range(int(seconds / DT)):
        moving = target.copy()
        if velocity is not None:
            moving[:3, 3] += velocity * k * DT
        state.update(q)
        step = servo.step(state, moving, state.T_world(frame), velocity)
        q = q.copy()
        q[servo.columns] += step.qd * DT
        steps.append(step)
        history.append(q.copy())
    return q, steps, history


@pytest.mark.parametrize("seed", range(4))
def test_pbvs_converges_without_overshoot(seed: int, profile: RobotProfile, nominal: NominalModel) -> None:
    rng = np.random.default_rng(seed)
    servo = ArmServo(nominal, "left", ArmServoSettings())
    q = profile.posture("ready")
    state = nominal.state(q)
    frame = profile.arms["left"].tcp_frame
    target = state.T_world(frame).copy()
    target[:3, 3] += rng.uniform(-0.08, 0.08, 3)
    target[:3, :3] = pin.exp3(rng.uniform(-0.15, 0.15, 3)) @ target[:3, :3]
    q, steps, _ = _integrate(servo, nominal, q, target, 6.0)
    errors = np.array([s.position_error for s in steps])
    assert errors[-1] < 5e-4 and steps[-1].rotation_error < np.radians(0.1)
    assert np.all(np.diff(errors) <= 1e-6), "the position error must fall monotonically (no overshoot)"


def test_joints_stay_inside_their_limits_and_speeds(profile: RobotProfile, nominal: NominalModel) -> None:
    servo = ArmServo(nominal, "left", ArmServoSettings())
    q = profile.posture("ready")
    state = nominal.state(q)
    target = state.T_world(profile.arms["left"].tcp_frame).copy()
    target[:3, 3] += [0.0, 0.45, 0.3]  # far out to the left: some joints end at their limits
    _, steps, history = _integrate(servo, nominal, q, target, 4.0)
    index = servo.columns
    margin = np.radians(ArmServoSettings().limit_margin_deg)
    limits_hit = 0
    for step, qk in zip(steps, history, strict=True):
        assert np.all(np.abs(step.qd) <= profile.arm_max_velocity("left") + 1e-12)
        assert np.all(qk[index] >= nominal.lower[index] + margin - 1e-6)
        assert np.all(qk[index] <= nominal.upper[index] - margin + 1e-6)
        limits_hit += int(step.limited)
    assert limits_hit > 0  # the check above was exercised


def test_damping_grows_near_a_singularity(profile: RobotProfile, nominal: NominalModel) -> None:
    servo = ArmServo(nominal, "right", ArmServoSettings())
    straight = profile.posture("ready")
    straight[profile.index(profile.arms["right"].joints)] = np.radians([-60, 0, 0, -85, 0, 0, 0])  # arm stretched
    state = nominal.state(straight)
    target = state.T_world(profile.arms["right"].tcp_frame).copy()
    target[0, 3] += 0.2  # beyond reach along the arm
    step = servo.step(state, target, state.T_world(profile.arms["right"].tcp_frame))
    assert step.damping > ArmServoSettings().damping
    assert np.all(np.isfinite(step.qd)) and np.all(np.abs(step.qd) <= profile.arm_max_velocity("right") + 1e-12)


def test_feedforward_tracks_a_moving_target(profile: RobotProfile, nominal: NominalModel) -> None:
    servo = ArmServo(nominal, "right", ArmServoSettings())
    q = profile.posture("tucked")
    target = nominal.state(q).T_world(profile.arms["right"].tcp_frame)
    _, steps, _ = _integrate(servo, nominal, q, target, 2.0, velocity=np.array([0.05, 0.0, 0.0]))
    assert not any(s.limited for s in steps)
    assert max(s.position_error for s in steps) < 1e-3  # without feedforward the lag would be v / k = 25 mm


def test_smooth_saturation_is_proportional_then_capped() -> None:
    small = smooth_saturate(np.array([0.001, 0.0, 0.0]), gain=2.0, limit=0.1)
    np.testing.assert_allclose(small, [0.002, 0, 0], rtol=1e-3)
    large = smooth_saturate(np.array([0.0, 3.0, 4.0]), gain=2.0, limit=0.1)
    assert abs(np.linalg.norm(large) - 0.1) < 1e-6
    np.testing.assert_allclose(large / np.linalg.norm(large), [0, 0.6, 0.8])


def test_external_force_sign_and_tare() -> None:
    sensor = ExternalForce(ForceSettings(filter_s=1e-6))
    R = np.eye(3)
    weight_support = np.array([0.0, 0.0, 6.4])  # the arm holds the hand up
    sensor.tare(R, weight_support)
    pushed_down = sensor.update(1.0, R, weight_support + [0.0, 0.0, 10.0])  # a person pushes down with 10 N
    np.testing.assert_allclose(pushed_down, [0, 0, -10.0], atol=1e-6)
    turned = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # the same load seen by a turned sensor: no force
    np.testing.assert_allclose(sensor.update(2.0, turned, turned.T @ weight_support), 0.0, atol=1e-6)


def test_force_safety_gives_way_beyond_the_onset() -> None:
    settings = ForceSettings(safety_threshold=8.0, onset=0.5, compliance=0.05)
    calm = safety_response(np.array([0.0, 3.0, 0.0]), settings)
    np.testing.assert_allclose(calm.velocity, 0.0)
    assert calm.task_weight == 1.0
    pushed = safety_response(np.array([0.0, 0.0, -6.0]), settings)
    np.testing.assert_allclose(pushed.velocity, [0, 0, -0.1])  # along the push, 0.05 m/s per newton beyond 4 N
    assert pushed.task_weight == pytest.approx(0.5)  # halfway from the onset to the threshold
    assert safety_response(np.array([12.0, 0.0, 0.0]), settings).task_weight == 0.0


def test_a_hand_backing_off_gives_way_to_a_lighter_touch() -> None:
    """``release`` (recovery): the same law between release_onset and release_threshold [N]."""
    settings = ForceSettings(safety_threshold=8.0, onset=0.6, compliance=0.03, release_onset=1.5,
                             release_threshold=4.0)
    under_a_handle = np.array([0.0, 0.0, -5.3])  # what a handle resting on a hand that lifted it presses
    task = safety_response(under_a_handle, settings)
    released = safety_response(under_a_handle, settings, release=True)
    assert task.task_weight == pytest.approx((8.0 - 5.3) / (8.0 - 4.8))  # the task still pulls
    np.testing.assert_allclose(task.velocity, [0, 0, -0.03 * 0.5])
    assert released.task_weight == 0.0  # backing off: the hand only gives way ...
    np.testing.assert_allclose(released.velocity, [0, 0, -0.03 * 3.8])  # ... at 0.03 m/s per newton beyond 1.5
    assert not safety_response(np.array([1.0, 0.0, 0.0]), settings, release=True).active
    with pytest.raises(ValueError, match="release_threshold"):
        ForceSettings(safety_threshold=3.0, release_threshold=4.0)
    with pytest.raises(ValueError, match="release_threshold"):
        ForceSettings(release_onset=4.0, release_threshold=4.0)


def test_in_release_mode_the_arm_moves_along_the_contact_not_back_to_its_target(profile: RobotProfile,
                                                                               nominal: NominalModel) -> None:
    """The whole arm step (ArmsControl): a hand pressed down by 5.3 N while its target lies 5 cm behind it. With
    the task's force safety the hand still moves mostly back (and would drag what it is caught under); backing off
    (``release``) it first drops free. Oracle: the TCP velocity J qd from the nominal model."""
    from dualservo.control import ArmsControl
    from dualservo.settings import load_settings

    control = load_settings().controller.control
    side = "left"
    state = nominal.state(profile.posture("ready"))
    frame = profile.arms[side].tcp_frame
    T_tcp = state.T_world(frame)
    behind = T_tcp.copy()
    behind[:3, 3] -= [0.05, 0.0, 0.0]  # back, horizontally (the robot faces +x)
    hands = {s: state.T_world(profile.arms[s].tcp_frame) for s in ("left", "right")}
    forces = {side: np.array([0.0, 0.0, -5.3]), "right": np.zeros(3)}
    servo = ArmServo(nominal, side, control.arm)
    J = state.jacobian(frame)[:3, servo.columns]
    moves = {}
    for mode in ("safety", "release"):
        step = ArmsControl(nominal, control).step(state, {side: behind, "right": None}, hands, forces, mode, {})[side]
        assert step is not None
        v = J @ step.qd
        moves[mode] = (float(-v[0]), float(-v[2]))  # (back towards the target, down along the force)
    assert moves["safety"][0] > 2 * moves["safety"][1] > 0  # mostly back
    assert moves["release"][1] > 10 * abs(moves["release"][0])  # down, not back: free first ...
    assert moves["release"][1] == pytest.approx(control.force.compliance * (5.3 - control.force.release_onset),
                                                rel=0.1)  # ... at the release law's speed


def test_internal_force_is_eased_symmetrically() -> None:
    settings = ForceSettings(internal_threshold=5.0, internal_compliance=0.01)
    left, right = np.array([0.0, 0.2, 1.0]), np.array([0.0, -0.2, 1.0])
    squeezed = internal_offsets(np.array([0, 8.0, -3]), np.array([0, -8.0, -3]), left, right, settings)
    np.testing.assert_allclose(squeezed[0], [0, 0.03, 0])  # hands move apart, 3 N beyond the threshold
    np.testing.assert_allclose(squeezed[1], [0, -0.03, 0])
    assert squeezed[2] == pytest.approx(8.0)
    weight_only = internal_offsets(np.array([0, 0, -6.0]), np.array([0, 0, -6.0]), left, right, settings)
    np.testing.assert_allclose(weight_only[0], 0.0)


def test_platform_servo_arrives(profile: RobotProfile) -> None:
    servo = PlatformServo(PlatformServoSettings(), profile.platform.max_twist)
    pose, target = np.array([-1.2, 0.5, 0.4]), np.array([0.05, 0.0, 0.0])
    for _ in range(3000):
        step = servo.step(pose, target)
        assert np.all(np.abs(step.twist) <= profile.platform.max_twist + 1e-12)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        pose = pose + DT * np.array([c * step.twist[0] - s * step.twist[1], s * step.twist[0] + c * step.twist[1],
                                     step.twist[2]])
        if step.arrived:
            break
    assert step.arrived and np.linalg.norm(pose[:2] - target[:2]) < 0.01


def test_taught_poses_give_world_targets_and_survive_a_file(tmp_path: object) -> None:
    rng = np.random.default_rng(3)

    def pose() -> RelativePose:
        T = np.eye(4)
        T[:3, :3] = pin.exp3(rng.normal(0, 0.3, 3))
        T[:3, 3] = rng.normal(0, 0.2, 3)
        return RelativePose.from_matrix(T)

    taught = TaughtTask("wok", "armar3", HandPoses("wok", pose(), pose()), HandPoses("wok", pose(), pose()))
    loaded = TaughtTask.load(taught.save(f"{tmp_path}/wok.toml"))
    T_world_object = np.eye(4)
    T_world_object[:3, :3] = pin.exp3(np.array([0, 0, 0.3]))
    T_world_object[:3, 3] = [0.6, 0.1, 0.9]
    for side in ("left", "right"):
        pre, grasp = loaded.targets(side, T_world_object)
        np.testing.assert_allclose(np.linalg.inv(T_world_object) @ grasp, taught.hand(side).grasp.matrix, atol=1e-5)
        np.testing.assert_allclose(np.linalg.inv(T_world_object) @ pre, taught.hand(side).pre.matrix, atol=1e-5)


def test_virtual_frame_moves_both_hands_together() -> None:
    left = np.eye(4)
    left[:3, 3] = [0.55, 0.2, 0.97]
    right = np.eye(4)
    right[:3, 3] = [0.57, -0.21, 0.96]
    T = virtual_frame(left[:3, 3], right[:3, 3])
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    raised = T.copy()
    raised[2, 3] += 0.1
    for hand in (left, right):
        moved = raised @ np.linalg.inv(T) @ hand  # eq. 7 with the virtual frame as the object
        np.testing.assert_allclose(moved[:3, 3] - hand[:3, 3], [0, 0, 0.1], atol=1e-12)
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0 and 0.4 < minimum_jerk(0.5) < 0.6


# --- the law's parts, and the compiled fast path against the readable reference ---------------------------


def _random_case(rng: np.random.Generator, profile: RobotProfile, nominal: NominalModel, servo: ArmServo,
                 ) -> tuple[KinematicState, np.ndarray, np.ndarray, np.ndarray | None, float]:
    """A random arm configuration (a third of the joints at or beyond their margins), target, estimate,
    feedforward and task weight."""
    q = profile.posture("ready")
    lower, upper = servo.position_limit.lower, servo.position_limit.upper
    arm = rng.uniform(lower, upper)
    at_margin = rng.random(arm.size) < 0.33
    arm[at_margin] = np.where(rng.random(arm.size) < 0.5, lower, upper)[at_margin] + rng.normal(0, 0.01, arm.size)[
        at_margin]
    q[servo.columns] = arm
    state = nominal.state(q)
    frame = profile.arms[servo.side].tcp_frame
    estimate = state.T_world(frame)
    estimate[:3, 3] += rng.normal(0, 0.01, 3)  # the visual estimate differs from FK
    target = estimate.copy()
    target[:3, 3] += rng.normal(0, rng.choice([0.005, 0.05, 0.3]), 3)
    target[:3, :3] = pin.exp3(rng.normal(0, rng.choice([0.01, 0.3, 1.5]), 3)) @ target[:3, :3]
    feedforward = rng.normal(0, 0.05, 3) if rng.random() < 0.5 else None
    return state, target, estimate, feedforward, float(rng.choice([1.0, rng.uniform(0, 1)]))


@pytest.mark.parametrize("side", ["left", "right"])
def test_compiled_step_equals_the_reference_law(side: str, profile: RobotProfile, nominal: NominalModel) -> None:
    """STYLE 17: the kernel solves the very problem :meth:`ArmServo.problem` builds, as :func:`solve` does."""
    rng = np.random.default_rng(11 if side == "left" else 12)
    servo = ArmServo(nominal, side, ArmServoSettings())  # type: ignore[arg-type]
    held_cases = 0
    for _ in range(400):
        state, target, estimate, feedforward, weight = _random_case(rng, profile, nominal, servo)
        problem, error = servo.problem(state, target, estimate, feedforward, weight)
        reference = solve(problem)
        step = servo.step(state, target, estimate, feedforward, weight)
        np.testing.assert_allclose(step.error, error, atol=1e-12)
        np.testing.assert_allclose(step.dx, problem.dx, atol=1e-12)
        np.testing.assert_allclose(step.qd, reference.qd, atol=1e-10)
        assert step.limited == reference.limited
        np.testing.assert_array_equal(step.held, reference.held)
        assert step.damping**2 == pytest.approx(problem.damping2, rel=1e-9)
        held_cases += int(step.held.any())
    assert held_cases > 40  # the hold-and-re-solve branch was exercised


def test_the_reference_solution_keeps_its_bounds_and_holds_joints_at_them(profile: RobotProfile,
                                                                          nominal: NominalModel) -> None:
    rng = np.random.default_rng(5)
    servo = ArmServo(nominal, "left", ArmServoSettings())
    for _ in range(200):
        state, target, estimate, feedforward, weight = _random_case(rng, profile, nominal, servo)
        problem, _ = servo.problem(state, target, estimate, feedforward, weight)
        low, high = velocity_bounds((servo.velocity_limit, servo.position_limit), state.q[servo.columns])
        np.testing.assert_array_equal(problem.low, low)
        solution = solve(problem)
        assert np.all(solution.qd >= problem.low - 1e-12) and np.all(solution.qd <= problem.high + 1e-12)
        assert np.all(np.abs(solution.qd) <= problem.max_velocity + 1e-12)
        if not solution.limited:  # inside the bounds the solution is the damped least-squares one
            J = problem.J
            free = J.T @ np.linalg.solve(J @ J.T + problem.damping2 * np.eye(6), problem.dx)
            np.testing.assert_allclose(solution.qd, servo.velocity_limit.scale(free), atol=1e-12)


def test_compiled_log3_and_singular_values_equal_pinocchio_and_numpy() -> None:
    rng = np.random.default_rng(3)
    angles = np.r_[rng.uniform(0, np.pi, 300), rng.uniform(0, 1e-6, 30), np.pi - rng.uniform(0, 2e-2, 30), 0.0]
    for angle in angles:
        axis = rng.normal(size=3)
        T_estimate = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)).homogeneous
        T_target = T_estimate.copy()
        T_target[:3, :3] = pin.exp3(axis / np.linalg.norm(axis) * angle) @ T_estimate[:3, :3]
        T_target[:3, 3] += rng.normal(0, 0.1, 3)
        np.testing.assert_allclose(kernel.pose_error(T_target, T_estimate), pose_error(T_estimate, T_target),
                                   atol=1e-9)
    for _ in range(50):
        J = rng.normal(size=(6, 7)) * rng.choice([1.0, 1e-3])
        np.testing.assert_allclose(kernel.singular_values(J), np.linalg.svd(J, compute_uv=False), atol=1e-10)


def test_the_compiled_reach_step_is_the_damped_least_squares_step() -> None:
    """Oracle: the step written with NumPy (saturate, Jc^T (Jc Jc^T + d^2 I)^-1, clip), on random Jacobians of 7 of 12
    joints, well-conditioned and nearly singular, errors short and long (both saturations)."""
    from dualservo.control.gain import saturate

    rng = np.random.default_rng(4)
    columns = np.array([2, 3, 4, 5, 6, 7, 8])
    for _ in range(300):
        J = rng.normal(size=(6, 12)) * rng.choice([1.0, 1e-3])
        error = rng.normal(size=6) * rng.choice([0.01, 1.0])
        q = rng.uniform(-1.0, 1.0, 12)
        lower, upper = np.full(7, -0.8), np.full(7, 0.8)
        Jc = J[:, columns]
        step = np.concatenate((saturate(error[:3], 0.05), saturate(error[3:], 0.3)))
        expected = q.copy()
        expected[columns] = np.clip(q[columns] + Jc.T @ np.linalg.solve(Jc @ Jc.T + 0.0025 * np.eye(6), step),
                                    lower, upper)
        kernel.reach_step(J, columns, error, 0.05, 0.3, 0.0025, q, lower, upper)
        np.testing.assert_allclose(q, expected, atol=1e-10)


@pytest.mark.parametrize("held", [False, True])
def test_feature_jacobians_match_finite_differences(held: bool, profile: RobotProfile, nominal: NominalModel) -> None:
    """dx = J qd for the hand's TCP and for an object held in the hand, against numerical differentiation."""
    side = "right"
    frame = profile.arms[side].tcp_frame
    hand = FramePoseFeature(nominal, frame, profile.index(profile.arms[side].joints))
    T_frame_object = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.5])), np.array([0.05, 0.12, -0.03])).homogeneous
    feature = HeldObjectFeature(hand, T_frame_object) if held else hand
    q = profile.posture("ready")
    qd = np.random.default_rng(1).normal(0, 0.5, hand.joints.size)

    def pose(q: np.ndarray) -> np.ndarray:
        T = nominal.state(q).T_world(frame)
        return T @ T_frame_object if held else T

    state = nominal.state(q)
    _, J = feature.error(state, pose(q), pose(q))
    h = 1e-6
    q_after = q.copy()
    q_after[hand.joints] += qd * h
    T0, T1 = pose(q), pose(q_after)
    numeric = np.r_[(T1[:3, 3] - T0[:3, 3]) / h, pin.log3(T1[:3, :3] @ T0[:3, :3].T) / h]  # world-axes twist
    np.testing.assert_allclose(J @ qd, numeric, atol=1e-5)


def test_damping_schedule_and_its_recheck() -> None:
    damping = SingularDamping(0.02, 0.08, 0.04, recheck_every=5)
    assert damping.schedule(0.1) == pytest.approx(0.02**2)
    assert damping.schedule(0.0) == pytest.approx(0.08**2)
    assert damping.schedule(0.02) == pytest.approx(0.02**2 + 0.75 * (0.08**2 - 0.02**2))
    stretched = np.diag([1.0, 1, 1, 1, 1, 0.0])[:, :6]
    assert damping.update(stretched) == pytest.approx(0.08**2)  # first step: checked
    for _ in range(4):  # held until the next check
        assert damping.update(np.eye(6)) == pytest.approx(0.08**2)
    assert damping.update(np.eye(6)) == pytest.approx(0.02**2)


def test_gain_schedule_is_the_smooth_saturation() -> None:
    schedule = GainSchedule(gain=2.0, limit=0.1)
    error = np.array([0.3, -0.4, 0.0])
    np.testing.assert_allclose(schedule(error), smooth_saturate(error, 2.0, 0.1))
    with pytest.raises(ValueError):
        GainSchedule(gain=0.0, limit=0.1)
