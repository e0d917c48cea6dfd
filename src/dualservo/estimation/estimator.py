"""The state estimator: hands and objects, fused from vision and kinematics (paper II-B, IV-B).

Two entry points: :meth:`StateEstimator.visual_update` with a perceived
frame that the gaze gate let through, and :meth:`StateEstimator.estimate`
every control tick with the current joint readings.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from dualservo.estimation.allocation import Allocation, allocate
from dualservo.estimation.hand import HandEstimate, HandEstimator
from dualservo.estimation.objects import ObjectEstimate, ObjectTracker
from dualservo.estimation.settings import EstimationSettings
from dualservo.model.nominal import NominalModel
from dualservo.perception.perceiver import Percept
from dualservo.robot.profile import SIDES, Side


@dataclass(frozen=True, slots=True)
class Estimate:
    """Hands and objects at one control tick."""

    time: float  # [s]
    hands: dict[Side, HandEstimate]
    objects: dict[str, ObjectEstimate]  # only objects seen at least once


@dataclass(frozen=True, slots=True)
class VisualUpdate:
    """What one frame changed."""

    capture_time: float
    allocation: Allocation
    hands_fixed: frozenset[Side]
    objects_used: frozenset[str]


class StateEstimator:
    def __init__(self, nominal: NominalModel, settings: EstimationSettings, objects: Iterable[str]) -> None:
        self.nominal = nominal
        self.settings = settings
        self.hands = {side: HandEstimator(nominal, side, settings) for side in SIDES}
        self.objects = {name: ObjectTracker(name, settings) for name in objects}
        self._capture = nominal.state()
        self._fixed_now: set[Side] = set()

    def visual_update(self, percept: Percept, q_capture: np.ndarray) -> VisualUpdate:
        """Allocate the frame's markers to hands (IV-B), fix the hands' offsets (eq. 1), track objects."""
        self._capture.update(q_capture)
        predicted = {side: hand.predicted_marker(self._capture) for side, hand in self.hands.items()}
        detections = [m.position for m in percept.markers]
        allocation = allocate(detections, predicted, self.settings.allocation_radius)
        for side, k in allocation.assigned.items():
            self.hands[side].fix(q_capture, percept.capture_time, detections[k])
            self._fixed_now.add(side)
        used = set()
        for name, observation in percept.objects.items():
            if name in self.objects and self.objects[name].observe(observation, percept.capture_time):
                used.add(name)
        return VisualUpdate(percept.capture_time, allocation, frozenset(allocation.assigned), frozenset(used))

    def object_poses(self, time: float) -> dict[str, np.ndarray]:
        """(4, 4) predicted pose of every object seen so far, at ``time`` (no other effect)."""
        poses = {}
        for name, tracker in self.objects.items():
            estimate = tracker.estimate(time)
            if estimate is not None:
                poses[name] = np.array(estimate.T_world_object)
        return poses

    def estimate(self, q_now: np.ndarray, time: float) -> Estimate:
        """Eq. (2) for both hands and the object tracks, at the readings ``q_now`` of ``time``."""
        hands = {side: hand.estimate(q_now, side in self._fixed_now) for side, hand in self.hands.items()}
        self._fixed_now.clear()
        objects = {}
        for name, tracker in self.objects.items():
            estimate = tracker.estimate(time)
            if estimate is not None:
                objects[name] = estimate
        return Estimate(time, hands, objects)
