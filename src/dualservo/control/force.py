"""Wrist forces: external force estimation, force safety (IV-D) and internal forces (IV-E).

A wrist sensor measures what the arm exerts on the hand: the hand's (and any
held object's) weight plus whatever the environment pushes. Taring stores that
load as a force constant in the world while nothing else touches the hand;
afterwards the external force is the change, turned into world axes with the
hand's orientation from forward kinematics:

    F_ext = -(R_world_sensor f_measured - F_load)

(With the sensor's sign, a person pushing the hand down raises the reading.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualservo.control.settings import ForceSettings
from dualservo.robot.types import freeze


class ExternalForce:
    """Low-passed external force on one hand, in world axes."""

    def __init__(self, settings: ForceSettings) -> None:
        self.settings = settings
        self.load = np.zeros(3)  # [N] the tared load in world axes
        self.tared = False
        self.force = np.zeros(3)  # [N] filtered external force
        self._last_time: float | None = None
        self._alpha = (0.0, 1.0)  # (time step [s], the low-pass weight for it)

    def tare(self, R_world_sensor: np.ndarray, measured: np.ndarray) -> None:
        """Take the present load (hand, and what it holds) as the zero of the external force."""
        self.load = R_world_sensor @ measured
        self.tared = True
        self.force = np.zeros(3)

    def update(self, time: float, R_world_sensor: np.ndarray, measured: np.ndarray) -> np.ndarray:
        """(3,) filtered external force [N] now."""
        if not self.tared:
            self.tare(R_world_sensor, measured)
        raw = self.load - R_world_sensor @ measured
        dt = 0.0 if self._last_time is None else max(time - self._last_time, 0.0)
        self._last_time = time
        if dt != self._alpha[0]:  # the control period is nearly always the same: so is the filter's weight
            self._alpha = (dt, 1.0 - np.exp(-dt / self.settings.filter_s) if dt > 0 else 1.0)
        self.force = self.force + self._alpha[1] * (raw - self.force)
        return self.force


@dataclass(frozen=True, slots=True)
class SafetyResponse:
    """How a hand answers an external force (IV-D): move along it, and pull less towards the task."""

    velocity: np.ndarray  # (3,) [m/s] along the force
    task_weight: float  # 1: the task as usual .. 0: the task waits while the hand gives way
    active: bool = True  # False below the onset: nothing to answer


_NO_RESPONSE = SafetyResponse(freeze(np.zeros(3)), 1.0, active=False)


def safety_response(force: np.ndarray, settings: ForceSettings, release: bool = False) -> SafetyResponse:
    """The answer to an external force on a hand (IV-D).

    Below ``onset`` (a fraction of the threshold) nothing happens. From there the
    hand gives way along the force, faster the harder it is pushed, and its pull
    towards the task target fades, to nothing at the threshold itself. A person
    pushing the hand thus meets a force that levels off near the threshold
    instead of growing with the push; once the push ends the task resumes.
    ``release``: a hand backing off, which gives way sooner (``release_onset`` to ``release_threshold``).
    """
    magnitude = math.sqrt(force @ force)
    if release:
        onset, threshold = settings.release_onset, settings.release_threshold
    else:
        onset, threshold = settings.onset * settings.safety_threshold, settings.safety_threshold
    if magnitude <= onset:
        return _NO_RESPONSE
    weight = max(0.0, (threshold - magnitude) / (threshold - onset))
    return SafetyResponse(force / magnitude * (magnitude - onset) * settings.compliance, weight)


def internal_offsets(force_left: np.ndarray, force_right: np.ndarray, p_left: np.ndarray, p_right: np.ndarray,
                     settings: ForceSettings) -> tuple[np.ndarray, np.ndarray, float]:
    """Target displacements of both hands that relieve the internal force of a closed chain (IV-E).

    The internal force is the part of the two external forces that pulls the
    hands apart or pushes them together along the line between them (the
    object's weight loads both alike and is not internal). Beyond the threshold
    each hand moves along that line to ease it. Returns (left, right, internal
    force [N], positive when the object pushes the hands apart).
    """
    axis = p_left - p_right
    axis = axis / max(math.sqrt(axis @ axis), 1e-9)
    internal = float((force_left @ axis - force_right @ axis) / 2)
    excess = np.sign(internal) * max(abs(internal) - settings.internal_threshold, 0.0)
    shift = excess * settings.internal_compliance * axis
    return shift, -shift, internal
