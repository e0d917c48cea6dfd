"""The state estimator: hands and objects, fused from vision and kinematics (paper II-B, IV-B).

Two entry points: :meth:`StateEstimator.visual_update` with a perceived
frame that the gaze gate let through and the kinematic state of its capture,
and :meth:`StateEstimator.estimate` every control tick with the state of the
current readings; the readings themselves go into :attr:`StateEstimator.readings`,
which gives a frame's capture configuration from those round it
(``estimation/readings.py``). Its :class:`~dualservo.estimation.modes.VisionMode`
says which visual feedback it takes (the paper's, or a baseline's).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable
from dataclasses import dataclass, field

import numpy as np

from dualservo.estimation.allocation import Allocation, allocate
from dualservo.estimation.hand import HandEstimate, HandEstimator
from dualservo.estimation.modes import VISION_MODES, VisionMode
from dualservo.estimation.objects import ObjectEstimate, ObjectTracker
from dualservo.estimation.readings import ReadingHistory
from dualservo.estimation.settings import EstimationSettings
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.perception.objects import HeldView
from dualservo.perception.perceiver import Percept
from dualservo.robot.profile import SIDES, Side


@dataclass(frozen=True, slots=True)
class Estimate:
    """Hands and objects at one control tick."""

    time: float  # [s]
    hands: dict[Side, HandEstimate]
    objects: dict[str, ObjectEstimate]  # only objects seen at least once
    held: dict[str, HeldView] = field(default_factory=dict)  # the latest view of each held object against its hand


@dataclass(frozen=True, slots=True)
class VisualUpdate:
    """What one frame changed."""

    capture_time: float
    allocation: Allocation
    hands_fixed: frozenset[Side]
    objects_used: frozenset[str]


class StateEstimator:
    def __init__(self, nominal: NominalModel, settings: EstimationSettings, objects: Iterable[str],
                 mode: VisionMode = VISION_MODES["servo"]) -> None:
        self.nominal = nominal
        self.settings = settings
        self.mode = mode
        self.hands = {side: HandEstimator(nominal, side, settings) for side in SIDES}
        self.objects = {name: ObjectTracker(name, settings) for name in objects}
        self._fixed_now: set[Side] = set()
        self.held_views: dict[str, HeldView] = {}  # per held object, its latest view (vision's check of the grip)
        self.readings = ReadingHistory(settings.capture_window_s)  # a frame's capture configuration from them

    def wanted(self) -> list[str]:
        """The objects to perceive in the next frame (``objects-once``: only those not yet located)."""
        return [name for name, tracker in self.objects.items() if self.mode.objects_tracked or not tracker.seen]

    def visual_update(self, percept: Percept, capture: KinematicState, carried: Collection[str] = ()) -> VisualUpdate:
        """Allocate the frame's markers to hands (IV-B), fix the hands' offsets (eq. 1), track objects.

        ``capture`` is the kinematic state of the frame's capture readings; ``carried``: the objects held in the
        hands now (a view of one is not taken as hidden by them).
        """
        predicted = {side: hand.predicted_marker(capture) for side, hand in self.hands.items()}
        detections = [m.position for m in percept.markers if m.colour == 0] if self.mode.hand_fixes else []
        radius = {side: self._allocation_radius(hand, capture) for side, hand in self.hands.items()}
        allocation = allocate(detections, predicted, radius)
        for side, k in allocation.assigned.items():
            hand = self.hands[side]
            hand.fix(capture, percept.capture_time, detections[k], self._pose_markers(hand, capture, detections[k],
                                                                                       percept))
            self._fixed_now.add(side)
        self.held_views.update(percept.held)
        used = set()
        hands = [hand.estimate(capture).position for hand in self.hands.values()] if percept.objects else []
        for name, observation in percept.objects.items():
            tracker = self.objects.get(name)
            if tracker is not None and tracker.observe(observation, percept.capture_time,
                                                       self._hidden(tracker, hands, percept.capture_time, carried)):
                used.add(name)
        return VisualUpdate(percept.capture_time, allocation, frozenset(allocation.assigned), frozenset(used))

    def _allocation_radius(self, hand: HandEstimator, capture: KinematicState) -> float:
        """How far from its prediction a hand's marker may be seen: ``allocation_radius`` after a fix, growing with
        the hand's uncertainty as it travels unseen, up to ``first_fix_radius`` (a hand never seen has that). A hand
        whose kinematics drifted farther than the fixed radius while unseen is found again."""
        s = self.settings
        widest = max(s.first_fix_radius, s.allocation_radius)
        if hand.fix_time is None:
            return widest
        return min(widest, max(s.allocation_radius, hand.estimate(capture).sigma))

    def _hidden(self, tracker: ObjectTracker, hands: list[np.ndarray], time: float, carried: Collection[str]) -> bool:
        """Whether a hand (``hands``: their positions at the capture) may hide part of the tracked object in a
        frame captured at ``time``: one within ``occlusion_radius`` of a part its track has seen (of its position
        if none), unless the object is carried."""
        radius = self.settings.occlusion_radius
        if radius <= 0 or tracker.name in carried:
            return False
        track = tracker.estimate(time)
        if track is None:
            return False
        parts = list(track.parts.values()) or [track.position]
        return any(np.linalg.norm(hand - part) < radius for hand in hands for part in parts)

    def _pose_markers(self, hand: HandEstimator, capture: KinematicState, marker: np.ndarray,
                      percept: Percept) -> np.ndarray | None:
        """(k - 1, 3) the hand's pose markers in this frame, each the ball of its colour nearest where it should be
        (within ``pose_marker_radius``); None unless all were seen."""
        if not any(m.colour for m in percept.markers):  # the wrist markers only (the paper's way)
            return None
        expected = hand.predicted_pose_markers(capture, marker)
        found = []
        for k, where in enumerate(expected, start=1):
            near = [(float(np.linalg.norm(m.position - where)), m.position) for m in percept.markers if m.colour == k]
            best = min(near, key=lambda pair: pair[0], default=None)
            if best is None or best[0] > self.settings.pose_marker_radius:
                return None
            found.append(best[1])
        return np.array(found)

    def forget(self, name: str) -> None:
        """Track ``name`` afresh from its next sighting (it was moved on purpose: the old track is no guide)."""
        self.objects[name] = ObjectTracker(name, self.settings)

    def object_estimates(self, time: float) -> dict[str, ObjectEstimate]:
        """Every object seen so far, predicted to ``time`` (no other effect)."""
        estimates = {}
        for name, tracker in self.objects.items():
            estimate = tracker.estimate(time)
            if estimate is not None:
                estimates[name] = estimate
        return estimates

    def object_poses(self, time: float) -> dict[str, np.ndarray]:
        """(4, 4) predicted pose of every object seen so far, at ``time`` (no other effect)."""
        return {name: np.array(e.T_world_object) for name, e in self.object_estimates(time).items()}

    def estimate(self, now: KinematicState, time: float) -> Estimate:
        """Eq. (2) for both hands and the object tracks, at the readings (state ``now``) of ``time``."""
        hands = {side: hand.estimate(now, side in self._fixed_now) for side, hand in self.hands.items()}
        self._fixed_now.clear()
        return Estimate(time, hands, self.object_estimates(time), dict(self.held_views))
