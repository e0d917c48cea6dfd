"""The nominal model: Jacobians against finite differences, names against the profile."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from dualservo.errors import ModelError
from dualservo.model import NominalModel
from dualservo.robot import SIDES, RobotProfile
from tests.conftest import random_configuration


@pytest.mark.parametrize("seed", range(5))
def test_frame_jacobians_match_finite_differences(seed: int, profile: RobotProfile, nominal: NominalModel) -> None:
    rng = np.random.default_rng(seed)
    q = random_configuration(profile, nominal, rng)
    state = nominal.state(q)
    frames = [profile.arms[s].tcp_frame for s in SIDES] + [profile.cameras[s].frame for s in SIDES]
    eps = 1e-6
    for frame in frames:
        J = state.jacobian(frame)
        T0 = state.T_world(frame)
        numeric = np.zeros_like(J)
        for k in range(profile.nq):
            dq = np.zeros(profile.nq)
            dq[k] = eps
            T1 = nominal.state(q + dq).T_world(frame)
            numeric[:3, k] = (T1[:3, 3] - T0[:3, 3]) / eps
            numeric[3:, k] = pin.log3(T1[:3, :3] @ T0[:3, :3].T) / eps
        np.testing.assert_allclose(J, numeric, atol=2e-5)


def test_an_unknown_frame_lists_the_valid_ones(nominal: NominalModel) -> None:
    with pytest.raises(ModelError, match="unknown frame 'tcp_x'; valid choices: .*tcp_l"):
        nominal.state().T_world("tcp_x")


def test_state_is_fresh_after_update(nominal: NominalModel, profile: RobotProfile) -> None:
    state = nominal.state()
    before = state.T_world("tcp_r")
    J_before = state.jacobian("tcp_r")
    q = state.q.copy()
    q[profile.index(["elbow_r"])] = 0.5
    state.update(q)
    assert not np.allclose(state.T_world("tcp_r"), before)
    assert not np.allclose(state.jacobian("tcp_r"), J_before)
