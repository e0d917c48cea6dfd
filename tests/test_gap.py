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
    head's encoders differ, and every joint's stops sit where its encoder reads the description's limits."""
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
    for joint in (*profile.head.joints, *profile.arms["left"].joints, *profile.arms["right"].joints):
        np.testing.assert_allclose(true_model.joint(joint).range + eyes.joint_offsets[joint],
                                   model.joint(joint).range, atol=1e-12)
    for side in SIDES:
        lens = eyes.lenses[profile.cameras[side].device]
        assert abs(lens.K[0, 0] / profile.cameras[side].K[0, 0] - 1) < 0.05 and lens.margin > 0


def test_a_joint_driven_to_its_limit_meets_its_stop_where_its_encoder_reads_the_limit(profile: RobotProfile,
                                                                                       nominal: NominalModel) -> None:
    """The stops sit where the encoders read the description's limits, the arms' as the head's: a joint driven to
    its limit is not pressed on against its stop by a drive that follows the encoder. Against simulator truth, the
    link stands off its drive at the limit as it does short of it (the sag only), on the arm joint whose offset
    would have met the stop first: until 2026-12-25 the true stops were the description's in true angles, and
    this joint (seed 0, upper_arm_l, 3.5 deg of offset) was pressed 3.0 deg on against its stop."""
    backend = SimBackend(settings(seed=0, **OPEN_FLOOR, **{"scene.objects": {}}), profile)
    truth = SimTruth(backend)
    offsets = {j: backend.gap.joint_offsets[j] for s in SIDES for j in profile.arms[s].joints}
    joint = max(offsets, key=lambda j: abs(offsets[j]))  # encoder - true angle
    side = next(s for s in SIDES if joint in profile.arms[s].joints)
    k = profile.arms[side].joints.index(joint)
    column = profile.index([joint])[0]
    lower, upper = nominal.lower[column], nominal.upper[column]  # the description's, the encoder's terms
    # on this side the old stop, the description's limit in the true angle, came before the encoder read the limit
    towards = 1.0 if offsets[joint] < 0 else -1.0
    limit = upper if towards > 0 else lower

    def stand_off(target: float) -> float:
        """[deg] the link's true angle less where its drive holds it, once the encoder stands at ``target``."""
        for _ in range(1200):
            q = backend.read().q[column]
            speed = float(np.clip((target - q) / 0.05, -0.5, 0.5))
            arms = {s: np.zeros(len(profile.arms[s].joints)) for s in SIDES}
            arms[side][k] = speed
            command = Command.zero(profile)
            backend.send(Command(arms=arms, head=command.head, hip=command.hip,
                                 platform_twist=command.platform_twist, hands=command.hands))
            backend.step()
        q = backend.read().q[column]
        assert abs(q - np.clip(target, lower, upper)) < np.radians(0.1)  # there (the limit: no farther)
        return float(np.degrees(truth.q()[column] - (q - offsets[joint])))

    assert abs(offsets[joint]) > np.radians(1.0)
    short = stand_off(limit - towards * np.radians(5.0))
    at_limit = stand_off(limit + towards * 0.05)  # asked beyond: the drive stops at the limit
    print(f"\n{joint}: offset {np.degrees(offsets[joint]):.2f} deg; link less drive, 5 deg short of the limit "
          f"{short:.3f} deg, at the limit {at_limit:.3f} deg")
    assert abs(at_limit - short) < 0.2
    backend.close()
