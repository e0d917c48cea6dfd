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
