"""Shared fixtures. Every random draw is seeded; seeds appear in test names or here."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dualservo.model import NominalModel
from dualservo.robot import Command, RobotProfile, StereoFrame, load_profile
from dualservo.robot.backend import RobotBackend
from dualservo.settings import Settings, load_settings

# Far from the counter: arms swing freely, nothing but the floor in reach.
OPEN_FLOOR = {"scene.robot.pose": [-1.5, 0.0, 0.0]}


@pytest.fixture(scope="session")
def profile() -> RobotProfile:
    return load_profile("armar3")


@pytest.fixture(scope="session")
def nominal(profile: RobotProfile) -> NominalModel:
    return NominalModel(profile)


@pytest.fixture(scope="session", params=["armar3", "pr2"])
def any_profile(request: pytest.FixtureRequest) -> RobotProfile:
    """Each robot the project ships, in turn (a test run once per robot)."""
    return load_profile(request.param)


def settings(**overrides: Any) -> Settings:
    """Default settings with dotted-key overrides, e.g. settings(**{"sim.gap.preset": "off"})."""
    return load_settings(overrides=overrides)


def random_configuration(profile: RobotProfile, nominal: NominalModel, rng: np.random.Generator,
                         span_deg: float | None = None, posture: str = "ready") -> np.ndarray:
    """A joint vector with arm, head and hip joints drawn within their limits.

    With ``span_deg`` the draw is within that many degrees of ``posture``
    (still inside the limits); the platform and fingers stay at zero.
    """
    q = profile.posture(posture)
    groups = [profile.hip.joints, profile.head.joints, *(profile.arms[s].joints for s in ("left", "right"))]
    for joints in groups:
        idx = profile.index(joints)
        lo, hi = nominal.lower[idx], nominal.upper[idx]
        if span_deg is not None:
            lo = np.maximum(lo, q[idx] - np.radians(span_deg))
            hi = np.minimum(hi, q[idx] + np.radians(span_deg))
        q[idx] = rng.uniform(lo, hi)
    return q


def next_frame(backend: RobotBackend, command: Command | None = None) -> StereoFrame:
    """Step (holding ``command``, default still) until a frame captured from now on arrives."""
    start = backend.read()
    hold = command if command is not None else Command.zero(backend.profile)
    while True:
        backend.send(hold)
        backend.step()
        frame = backend.read().stereo
        if frame is not None and frame.capture_time > start.time:
            return frame
