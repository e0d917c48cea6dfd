"""The reality gap: what visual servoing has to remove."""

from __future__ import annotations

import numpy as np

from dualservo.model import NominalModel
from dualservo.robot import SIDES, Command, RobotProfile
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.gap import PRESETS, gap_parameters
from dualservo.sim.operator import SimOperator
from dualservo.sim.settings import GapSettings
from tests.conftest import OPEN_FLOOR, random_configuration, settings


def _tcp_errors(profile: RobotProfile, nominal: NominalModel, preset: str, seeds: range,
                configurations: int) -> np.ndarray:
    """True TCP position errors of nominal FK [m], after the arms have sagged to rest."""
    errors = []
    for seed in seeds:
        backend = SimBackend(settings(seed=seed, **{"sim.gap.preset": preset, **OPEN_FLOOR}), profile)
        truth, operator = SimTruth(backend), SimOperator(backend)
        rng = np.random.default_rng(seed)
        for _ in range(configurations):
            operator.place_robot(random_configuration(profile, nominal, rng, span_deg=40.0))
            for _ in range(60):  # 0.6 s: the servos settle under gravity
                backend.send(Command.zero(backend.profile))
                backend.step()
            state = nominal.state(backend.read().q)
            for side in SIDES:
                frame = profile.arms[side].tcp_frame
                errors.append(np.linalg.norm(state.T(profile.base_frame, frame)[:3, 3]
                                             - truth.T_platform(frame)[:3, 3]))
        backend.close()
    return np.array(errors)


def test_default_gap_tcp_error_is_what_the_issue_asks(profile: RobotProfile, nominal: NominalModel) -> None:
    errors = _tcp_errors(profile, nominal, "default", range(4), 8)
    median = float(np.median(errors)) * 1e3
    print(f"\ndefault gap, {errors.size} TCPs: nominal FK error median {median:.1f} mm, "
          f"p90 {np.percentile(errors, 90) * 1e3:.1f} mm, max {errors.max() * 1e3:.1f} mm")
    assert 10.0 <= median <= 40.0


def test_gap_off_stays_exact_under_physics(profile: RobotProfile, nominal: NominalModel) -> None:
    """With the gap off the arms' weight is cancelled: no sag, so FK stays exact at rest."""
    errors = _tcp_errors(profile, nominal, "off", range(1), 6)
    print(f"\ngap off under physics: max TCP error {errors.max() * 1e6:.3f} um")
    assert errors.max() < 1e-5


def test_large_gap_is_larger_than_default(profile: RobotProfile, nominal: NominalModel) -> None:
    default = _tcp_errors(profile, nominal, "default", range(2), 4)
    large = _tcp_errors(profile, nominal, "large", range(2), 4)
    assert np.median(large) > 1.3 * np.median(default)


def test_overrides_replace_single_preset_values() -> None:
    parameters = gap_parameters(GapSettings(preset="default", camera_latency_s=0.1))
    assert parameters.camera_latency_s == 0.1
    assert parameters.arm_joint_offset_deg == PRESETS["default"].arm_joint_offset_deg


def test_a_seed_names_one_robot(profile: RobotProfile) -> None:
    a = SimBackend(settings(seed=7), profile)
    b = SimBackend(settings(seed=7), profile)
    c = SimBackend(settings(seed=8), profile)
    assert a.gap.joint_offsets == b.gap.joint_offsets
    assert a.gap.joint_offsets != c.gap.joint_offsets
    np.testing.assert_array_equal(a.read().q, b.read().q)
    for backend in (a, b, c):
        backend.close()


def test_imperfect_eyes_are_the_default_robot_with_its_eyes_drawn_after(profile: RobotProfile) -> None:
    """A seed names the same arms with or without imperfect eyes (their draws come last); only the eyes and the
    head's encoders differ, and the head's stops sit where its encoders read the description's limits."""
    from dualservo.sim.gap import apply_gap, draw_gap
    from dualservo.sim.world import build_world

    scene = settings(**{"scene.objects": {}})
    model = build_world(scene, profile, np.random.default_rng(0)).model
    default = draw_gap(PRESETS["default"], model, profile, np.random.default_rng(7))
    eyes = draw_gap(PRESETS["imperfect-eyes"], model, profile, np.random.default_rng(7))
    assert default.lenses == {} and set(eyes.lenses) == {profile.cameras[s].device for s in SIDES}
    for side in SIDES:
        for joint in profile.arms[side].joints:
            assert eyes.joint_offsets[joint] == default.joint_offsets[joint]
    for body, offset in default.body_offsets.items():
        np.testing.assert_array_equal(eyes.body_offsets[body], offset)
    head = [eyes.joint_offsets[j] for j in profile.head.joints]
    assert all(default.joint_offsets[j] == 0.0 for j in profile.head.joints) and np.std(head) > 0
    true_model = build_world(scene, profile, np.random.default_rng(0)).model  # a second copy of the description
    apply_gap(eyes, true_model, profile)
    for joint in profile.head.joints:
        np.testing.assert_allclose(true_model.joint(joint).range + eyes.joint_offsets[joint],
                                   model.joint(joint).range, atol=1e-12)
    for side in SIDES:
        lens = eyes.lenses[profile.cameras[side].device]
        assert abs(lens.K[0, 0] / profile.cameras[side].K[0, 0] - 1) < 0.05 and lens.margin > 0
