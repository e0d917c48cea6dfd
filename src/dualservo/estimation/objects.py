"""Object tracking between sightings (paper II-B).

The last visually verified pose is kept; while the object is not recognized,
its pose is derived from that one and, for a moving object, from the velocity
estimated over the recent observations. Every estimate says how old it is and
how uncertain.

An observation far from the track's prediction is held back as an outlier (a
hand hiding half a handle can make a wrong pose fit well); only if several such
observations in a row agree with each other does the track restart from them.
A view taken while a hand may hide the object (the estimator decides: a free
hand near one of its parts) never moves the track nor joins a restart: near a
standing track it confirms the track (a sighting), far off it is a
contradiction; a stale or moving track learns nothing from it.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from dualservo.estimation.settings import EstimationSettings
from dualservo.geometry import rotation_z, wrap_angle, yaw
from dualservo.perception.objects import ObjectObservation
from dualservo.robot.types import freeze, frozen_array


@dataclass(frozen=True, slots=True)
class ObjectEstimate:
    name: str
    T_world_object: np.ndarray  # (4, 4) predicted to the requested time
    velocity: np.ndarray  # (3,) [m/s]
    yaw_rate: float  # [rad/s]
    last_seen: float  # capture time of the last view used, or of a hidden one that confirmed the track [s]
    age: float  # [s] since then
    sigma: float  # [m] position uncertainty
    misses: int = 0  # frames in a row that looked for it and neither used nor confirmed a view
    # every part seen in this track (a handle, ...), where the track puts it now [m]; a hand may hide one
    parts: dict[str, np.ndarray] = field(default_factory=dict)
    # frames since the last used one that saw it elsewhere (outliers, hidden or not): it may have moved
    contradictions: int = 0
    last_used: float | None = None  # capture time of the last view used [s] (None: last_seen)

    @property
    def localized(self) -> float:
        """Capture time of the last view that located it (a hidden view that confirmed it does not) [s]."""
        return self.last_seen if self.last_used is None else self.last_used

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_object", frozen_array(self.T_world_object, (4, 4)))
        object.__setattr__(self, "velocity", frozen_array(self.velocity, (3,)))

    @property
    def position(self) -> np.ndarray:
        return self.T_world_object[:3, 3]


class _Motion(NamedTuple):
    """A track's fitted motion over its window."""

    velocity: np.ndarray  # (3,) [m/s], read-only
    yaw_rate: float  # [rad/s]
    anchor: np.ndarray  # (3,) fitted position at the last observation [m]
    anchor_yaw: float  # fitted yaw there [rad]
    speed: float  # |velocity| [m/s]
    still_pose: np.ndarray | None = None  # (4, 4) read-only: the pose at every time, for a standing object
    still_parts: dict[str, np.ndarray] | None = None  # its parts there, read-only (W) [m]


def _predicted(last_pose: np.ndarray, motion: _Motion, horizon: float) -> np.ndarray:
    """(4, 4) read-only: the last observed pose moved and turned (about W's z axis) over ``horizon`` [s]."""
    T = last_pose.copy()
    T[:3, :3] = rotation_z(motion.anchor_yaw - yaw(last_pose) + motion.yaw_rate * horizon) @ last_pose[:3, :3]
    T[:3, 3] = motion.anchor + motion.velocity * horizon
    return freeze(T)


class ObjectTracker:
    """One object: recent complete observations, a velocity fit, prediction."""

    def __init__(self, name: str, settings: EstimationSettings) -> None:
        self.name = name
        self.settings = settings
        self._history: deque[tuple[float, np.ndarray, float]] = deque()  # (time, pose, residual)
        self._parts: dict[str, np.ndarray] = {}  # part -> (3,) in the object's frame, as last seen
        self._outliers: list[tuple[float, np.ndarray]] = []
        self.rejected = 0
        self.misses = 0
        self._fitted: _Motion | None = None  # cleared by new observations
        self._confirmed = -np.inf  # capture time of the last hidden view that agreed with the track [s]
        self._hidden_off = 0  # hidden views far from the track since the last used view

    @property
    def seen(self) -> bool:
        return bool(self._history)

    def observe(self, observation: ObjectObservation, capture_time: float, hidden: bool = False) -> bool:
        """Take an observation; returns whether it was used (complete and good enough).

        A frame that looked for the object and did not use it counts as a miss; a used one ends the run.
        ``hidden``: a hand may hide part of the object in this view, which then only tells whether it disagrees
        with the track (neither a use nor a miss).
        """
        if hidden and self._history:
            self._contradicts(observation, capture_time)
            return False
        used = self._take(observation, capture_time)
        self.misses = 0 if used else self.misses + 1
        return used

    def _contradicts(self, observation: ObjectObservation, capture_time: float) -> None:
        """A hidden view: near a standing track it confirms it (seen where tracked, though it moves nothing);
        far from any fresh track it is a contradiction. A stale track cannot be checked; a moving one is not
        confirmed (its prediction would go stale while it seemed fresh)."""
        if observation.T_world_object is None or observation.quality < self.settings.object_min_quality:
            return
        predicted = self.estimate(capture_time)
        if predicted is None or predicted.age > self.settings.max_prediction_s:
            return
        if not self._near(np.array(observation.T_world_object), predicted):
            self.rejected += 1
            self._hidden_off += 1
        elif not predicted.velocity.any() and predicted.yaw_rate == 0.0:
            self._confirmed = capture_time
            self.misses = 0

    def _take(self, observation: ObjectObservation, capture_time: float) -> bool:
        if observation.T_world_object is None or observation.quality < self.settings.object_min_quality:
            return False
        if self._history and capture_time <= self._history[-1][0]:
            return False
        T = np.array(observation.T_world_object)
        if self._history and not self._consistent(T, capture_time):
            self.rejected += 1
            self._outliers.append((capture_time, T))
            if not self._outliers_agree():
                return False
            self._history.clear()  # the object really is elsewhere now: start over from the outliers
            self._parts.clear()
            self._confirmed = -np.inf
            self._hidden_off = 0
            self._fitted = None
            for t, pose in self._outliers[:-1]:
                self._history.append((t, pose, observation.residual_px))
        self._outliers.clear()
        self._hidden_off = 0
        self._fitted = None
        self._history.append((capture_time, np.array(observation.T_world_object), observation.residual_px))
        self._parts.update({k: np.linalg.solve(T, np.r_[v, 1.0])[:3] for k, v in observation.parts.items()})
        while self._history and self._history[0][0] < capture_time - self.settings.object_window_s:
            self._history.popleft()
        return True

    def _consistent(self, T: np.ndarray, time: float) -> bool:
        predicted = self.estimate(time)
        if predicted is None or predicted.age > self.settings.max_prediction_s:
            return True
        return self._near(T, predicted)

    def _near(self, T: np.ndarray, predicted: ObjectEstimate) -> bool:
        """Whether a seen pose lies within the outlier gate of the prediction."""
        distance = float(np.linalg.norm(T[:3, 3] - predicted.position))
        turn = abs(wrap_angle(yaw(T) - yaw(predicted.T_world_object)))
        return distance <= self.settings.outlier_distance and turn <= np.radians(self.settings.outlier_yaw_deg)

    def _outliers_agree(self) -> bool:
        recent = self._outliers[-self.settings.outlier_run :]
        if len(recent) < self.settings.outlier_run:
            return False
        positions = np.array([p[:3, 3] for _, p in recent])
        return float(np.max(np.linalg.norm(positions - positions.mean(axis=0), axis=1))) < 0.01

    def estimate(self, time: float) -> ObjectEstimate | None:
        if not self._history:
            return None
        last_time, last_pose, _ = self._history[-1]
        if self._fitted is None:
            self._fitted = self._fit(last_time, last_pose)
        motion = self._fitted
        seen = max(last_time, self._confirmed)  # a hidden view that agreed counts as a sighting
        age = max(time - seen, 0.0)
        horizon = min(max(time - last_time, 0.0), self.settings.max_prediction_s)
        # a standing object has the same pose at any time
        T = motion.still_pose if motion.still_pose is not None else _predicted(last_pose, motion, horizon)
        # Uncertainty: the observation's, plus half the distance extrapolated, plus growth once stale.
        sigma = self.settings.visual_sigma + 0.5 * motion.speed * horizon + max(age - horizon, 0.0) * 0.05
        parts = dict(motion.still_parts) if motion.still_parts is not None else self._parts_at(T)
        return ObjectEstimate(self.name, T, motion.velocity, motion.yaw_rate, seen, age, sigma, self.misses,
                              parts, len(self._outliers) + self._hidden_off, last_time)

    def _fit(self, last_time: float, last_pose: np.ndarray) -> _Motion:
        velocity, yaw_rate, anchor, anchor_yaw = self._least_squares(last_time, last_pose)
        motion = _Motion(freeze(np.array(velocity)), yaw_rate, anchor, anchor_yaw, float(np.linalg.norm(velocity)))
        if yaw_rate == 0.0 and not velocity.any():
            still = _predicted(last_pose, motion, 0.0)
            parts = {k: freeze(p) for k, p in self._parts_at(still).items()}
            motion = motion._replace(still_pose=still, still_parts=parts)
        return motion

    def _parts_at(self, T: np.ndarray) -> dict[str, np.ndarray]:
        """Every part seen, where the object's pose ``T`` puts it (W) [m]."""
        return {k: T[:3, :3] @ p + T[:3, 3] for k, p in self._parts.items()}

    def _least_squares(self, last_time: float, last_pose: np.ndarray) -> tuple[np.ndarray, float, np.ndarray, float]:
        """Velocity and yaw rate by least squares over the window; the fitted pose at the last time.

        A velocity is believed only when the observations show it: enough of them, over a long enough
        stretch, and faster than both the dead band and three standard errors of the fit. Three noisy
        poses 60 ms apart otherwise make a standing object "move" at 10 cm/s, and extrapolating that
        for two seconds puts it 20 cm away, out of view and never seen again. Nor is a jump a velocity:
        when two standing levels (the poses before and after some split) explain the observations better
        than a steady motion does, the fits changed their mind (PR2's wok, seen by one handle, fitted
        alternately 6 and 24 mm from where it stood), and the object is taken to stand.
        """
        s = self.settings
        times = np.array([h[0] for h in self._history]) - last_time
        positions = np.array([h[1][:3, 3] for h in self._history])
        yaws = np.unwrap([yaw(h[1]) for h in self._history])
        still = (np.zeros(3), 0.0, positions.mean(axis=0), float(np.mean(yaws)))
        spread = float(np.sum((times - times.mean()) ** 2))
        if len(times) < s.velocity_min_observations or times[-1] - times[0] < s.velocity_min_span_s:
            return still
        A = np.c_[times, np.ones_like(times)]
        (velocity, anchor), residuals, *_ = np.linalg.lstsq(A, positions, rcond=None)
        noise = max(float(np.sum(residuals)) / (3 * (len(times) - 2)), s.visual_sigma**2)  # per axis [m^2]
        standard_error = np.sqrt(3 * noise / spread)  # of the speed [m/s]
        speed = float(np.linalg.norm(velocity))
        if speed < max(s.velocity_deadband, 3 * standard_error) or _a_jump(positions, float(np.sum(residuals))):
            return still
        (yaw_rate, anchor_yaw), *_ = np.linalg.lstsq(A, yaws, rcond=None)
        return velocity, float(yaw_rate), anchor, float(anchor_yaw)


def _a_jump(positions: np.ndarray, moving: float) -> bool:
    """Whether two standing levels, split anywhere with two observations or more on either side, leave a smaller
    sum of squared residuals than ``moving``, the steady motion's, for ``positions`` (n, 3) in time order."""
    n = len(positions)
    total, squares = np.cumsum(positions, axis=0), np.cumsum(np.sum(positions**2, axis=1))
    for k in range(2, n - 1):  # the first k observations at one level, the other n - k at another
        before = squares[k - 1] - float(total[k - 1] @ total[k - 1]) / k
        rest, rest_squares = total[-1] - total[k - 1], squares[-1] - squares[k - 1]
        after = rest_squares - float(rest @ rest) / (n - k)
        if before + after < moving:
            return True
    return False
