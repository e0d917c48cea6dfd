"""One description file, two models: Pinocchio's nominal FK against MuJoCo's truth."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from dualservo.model import NominalModel
from dualservo.robot import SIDES, RobotProfile
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.operator import SimOperator
from tests.conftest import OPEN_FLOOR, random_configuration, settings


def test_description_loads_in_mujoco_and_pinocchio(profile: RobotProfile) -> None:
    model = mujoco.MjModel.from_xml_path(str(profile.description_path))
    pin_model = pin.buildModelFromMJCF(str(profile.description_path))
    assert model.nq == pin_model.nq == profile.nq == 39
    names = [model.joint(j).name for j in range(model.njnt)]
    assert tuple(names) == profile.joint_names


def test_joint_limits_agree_with_the_reference_table(nominal: NominalModel, profile: RobotProfile) -> None:
    """A few limits straight from shared/reference/armar3-kinematics.md (degrees)."""
    expected = {"shoulder_1_r": (-106.9, 80.0), "elbow_l": (-123.0, 55.0), "wrist_2_r": (-30.9, 50.9),
                "eye_tilt": (-30.0, 45.0), "eye_pan_l": (-30.0, 30.0), "hip_yaw": (-45.0, 45.0)}
    for joint, (lo, hi) in expected.items():
        i = profile.index([joint])[0]
        assert abs(np.degrees(nominal.lower[i]) - lo) < 1e-9
        assert abs(np.degrees(nominal.upper[i]) - hi) < 1e-9


def test_zero_configuration_matches_the_reference_positions(nominal: NominalModel) -> None:
    """TCP and camera centres at zero angles (reference table, Simox frame rotated to x forward)."""
    state = nominal.state()
    np.testing.assert_allclose(state.T_world("tcp_r")[:3, 3], [0.513, -0.3195, 1.0775], atol=1e-9)
    np.testing.assert_allclose(state.T_world("tcp_l")[:3, 3], [0.513, 0.3195, 1.0775], atol=1e-9)
    np.testing.assert_allclose(state.T_world("eye_l_cv")[:3, 3], [0.243, 0.0465, 1.6675], atol=1e-9)
    np.testing.assert_allclose(state.T_world("eye_r_cv")[:3, 3], [0.243, -0.0465, 1.6675], atol=1e-9)
    # Optical axis (camera z) forward at zero angles.
    np.testing.assert_allclose(state.T_world("eye_l_cv")[:3, 2], [1.0, 0.0, 0.0], atol=1e-12)


def _angle(R: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(R)))


def test_gap_off_nominal_fk_equals_truth_over_50_configurations(profile: RobotProfile,
                                                                 nominal: NominalModel) -> None:
    rng = np.random.default_rng(20261212)
    backend = SimBackend(settings(**{"sim.gap.preset": "off", **OPEN_FLOOR}), profile)
    truth, operator = SimTruth(backend), SimOperator(backend)
    worst_position, worst_rotation = 0.0, 0.0
    for _ in range(50):
        operator.place_robot(random_configuration(profile, nominal, rng))
        state = nominal.state(backend.read().q)
        frames = [profile.arms[s].tcp_frame for s in SIDES] + [profile.arms[s].marker_frame for s in SIDES]
        for frame in frames:
            T_nominal = state.T(profile.base_frame, frame)
            T_true = truth.T_platform(frame)
            worst_position = max(worst_position, float(np.linalg.norm(T_nominal[:3, 3] - T_true[:3, 3])))
            worst_rotation = max(worst_rotation, _angle(T_nominal[:3, :3].T @ T_true[:3, :3]))
        for side in SIDES:
            T_nominal = state.T(profile.base_frame, profile.cameras[side].frame)
            T_true = np.linalg.inv(truth.T_kitchen_platform()) @ truth.T_kitchen_camera(side)
            worst_position = max(worst_position, float(np.linalg.norm(T_nominal[:3, 3] - T_true[:3, 3])))
            worst_rotation = max(worst_rotation, _angle(T_nominal[:3, :3].T @ T_true[:3, :3]))
    backend.close()
    print(f"\ngap off, 50 configurations: worst position {worst_position:.2e} m, rotation {worst_rotation:.2e} rad")
    assert worst_position < 1e-6
    assert worst_rotation < 1e-6
