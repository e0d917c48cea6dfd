"""Object tracking between sightings (paper II-B).

The last visually verified pose is kept; while the object is not recognized,
its pose is derived from that one and, for a moving object, from the velocity
estimated over the recent observations. Every estimate says how old it is and
how uncertain.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from dualservo.estimation.settings import EstimationSettings
from dualservo.perception.objects import ObjectObservation
from dualservo.robot.types import frozen_array


@dataclass(frozen=True, slots=True)
class ObjectEstimate:
    name: str
    T_world_object: np.ndarray  # (4, 4) predicted to the requested time
    velocity: np.ndarray  # (3,) [m/s]
    yaw_rate: float  # [rad/s]
    last_seen: float  # capture time of the last observation used [s]
    age: float  # [s] since then
    sigma: float  # [m] position uncertainty
    parts: dict[str, np.ndarray] = field(default_factory=dict)  # last observed part positions (not predicted)

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_object", frozen_array(self.T_world_object, (4, 4)))
        object.__setattr__(self, "velocity", frozen_array(self.velocity, (3,)))

    @property
    def position(self) -> np.ndarray:
        return self.T_world_object[:3, 3]


def _yaw(T: np.ndarray) -> float:
    return float(np.arctan2(T[1, 0], T[0, 0]))


def _rotate_z(T: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = T.copy()
    out[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ T[:3, :3]
    return out


class ObjectTracker:
    """One object: recent complete observations, a velocity fit, prediction."""

    def __init__(self, name: str, settings: EstimationSettings) -> None:
        self.name = name
        self.settings = settings
        self._history: deque[tuple[float, np.ndarray, float]] = deque()  # (time, pose, residual)
        self._parts: dict[str, np.ndarray] = {}

    @property
    def seen(self) -> bool:
        return bool(self._history)

    def observe(self, observation: ObjectObservation, capture_time: float) -> bool:
        """Take an observation; returns whether it was used (complete and good enough)."""
        if observation.T_world_object is None or observation.quality < self.settings.object_min_quality:
            return False
        if self._history and capture_time <= self._history[-1][0]:
            return False
        self._history.append((capture_time, np.array(observation.T_world_object), observation.residual_px))
        self._parts = {k: np.array(v) for k, v in observation.parts.items()}
        while self._history and self._history[0][0] < capture_time - self.settings.object_window_s:
            self._history.popleft()
        return True

    def estimate(self, time: float) -> ObjectEstimate | None:
        if not self._history:
            return None
        last_time, last_pose, _ = self._history[-1]
        velocity, yaw_rate, anchor, anchor_yaw = self._fit(last_time, last_pose)
        age = max(time - last_time, 0.0)
        horizon = min(age, self.settings.max_prediction_s)
        T = last_pose.copy()
        T[:3, 3] = anchor + velocity * horizon
        T = _rotate_z(T, anchor_yaw - _yaw(last_pose) + yaw_rate * horizon)
        # Uncertainty: the observation's, plus half the distance extrapolated, plus growth once stale.
        sigma = self.settings.visual_sigma + 0.5 * float(np.linalg.norm(velocity)) * horizon + (age - horizon) * 0.05
        return ObjectEstimate(self.name, T, velocity, yaw_rate, last_time, age, sigma, dict(self._parts))

    def _fit(self, last_time: float, last_pose: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float]:
        """Velocity and yaw rate by least squares over the window; the fitted pose at the last time."""
        if len(self._history) < 3:
            return np.zeros(3), 0.0, last_pose[:3, 3].copy(), _yaw(last_pose)
        times = np.array([h[0] for h in self._history]) - last_time
        positions = np.array([h[1][:3, 3] for h in self._history])
        yaws = np.unwrap([_yaw(h[1]) for h in self._history])
        A = np.c_[times, np.ones_like(times)]
        (velocity, anchor), *_ = np.linalg.lstsq(A, positions, rcond=None)
        (yaw_rate, anchor_yaw), *_ = np.linalg.lstsq(A, yaws, rcond=None)
        if np.linalg.norm(velocity) < self.settings.velocity_deadband:
            return np.zeros(3), 0.0, positions.mean(axis=0), float(np.mean(yaws))
        return velocity, float(yaw_rate), anchor, float(anchor_yaw)
