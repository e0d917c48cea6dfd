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
    PlatformServo,
    PlatformServoSettings,
    internal_offsets,
    safety_response,
    smooth_saturate,
)
from dualservo.model import NominalModel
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
        step = servo.step(q, moving, state.T_world(frame)[:3, 3], velocity)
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
    step = servo.step(straight, target, state.T_world(profile.arms["right"].tcp_frame)[:3, 3])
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
