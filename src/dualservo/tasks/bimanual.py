"""Bimanual visual servoing for grasping (paper IV-D, Fig. 4 and 5).

1. Initialization: the gaze rests on the central area so that the object (or
   objects) is seen whole and its pose determined.
2. Both hands servo to their pre-poses, then along the approach direction
   p_grasp - p_pre to their grasp poses (eq. 3, recomputed from the tracked
   object every tick). The gaze alternates between the areas between each hand
   and its target unless both fit one view; hands and objects are measured in
   the same stereo pairs.
3. When a hand's error falls below the switching threshold, it takes its next
   pose; once both hands are at their grasp poses, with a recent visual fix,
   the fingers close.
"""

from __future__ import annotations

import numpy as np

from dualservo.estimation import Estimate
from dualservo.gaze import AttentionPlanner
from dualservo.geometry import distance, rotation_angle
from dualservo.robot.profile import SIDES, Side
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.settings import GraspSettings

_ABOVE_CENTRE = np.array([0.0, 0.0, 0.05])  # [m] the objects' centre is looked at this far above their origins


class BimanualGrasp:
    """Phases: init, approach (pre), grasp, close, done."""

    def __init__(self, taught: TaughtTask, settings: GraspSettings, attention: AttentionPlanner) -> None:
        self.taught = taught
        self.settings = settings
        self.attention = attention
        self.phase = "init"
        self.started: float | None = None
        self.phase_started = 0.0
        self.stage: dict[Side, str] = {side: "pre" for side in SIDES}
        self.errors: dict[Side, tuple[float, float]] = {side: (np.inf, np.inf) for side in SIDES}
        self.targets: dict[Side, np.ndarray] = {}

    def _enter(self, phase: str, time: float) -> None:
        self.phase = phase
        self.phase_started = time

    def _objects_seen_now(self, estimate: Estimate) -> bool:
        """Every object seen just now, in the initialization view (not only predicted)."""
        fresh = self.settings.object_fresh_s
        return all(name in estimate.objects and estimate.objects[name].age <= fresh for name in self.taught.objects)

    def _target(self, side: Side, estimate: Estimate, stage: str) -> np.ndarray:
        hand = self.taught.hand(side)
        return estimate.objects[hand.object].T_world_object @ (hand.pre if stage == "pre" else hand.grasp).matrix

    def step(self, context: TickContext) -> TaskOutput:
        s = self.settings
        t = context.time
        if self.started is None:
            self.started = t
            self.phase_started = t
        if t - self.started > s.timeout_s:
            remaining = ", ".join(f"{side} {self.errors[side][0] * 1e3:.0f} mm" for side in SIDES
                                  if np.isfinite(self.errors[side][0]))
            return TaskOutput(self.phase, failure=f"grasp not completed within {s.timeout_s:.0f} s (phase "
                                                  f"{self.phase}; still to go: {remaining or 'not started'})")
        estimate = context.estimate
        centre = self._object_centre(estimate)
        if self.phase == "init":
            return self._init(context, centre)
        if self.phase in ("approach", "grasp"):
            return self._servo(context)
        assert centre is not None  # objects once seen stay tracked
        if self.phase == "close":
            if t - self.phase_started >= s.close_s:
                self._enter("done", t)
            return TaskOutput("close", arm_targets=dict(self.targets), gaze=point_area(centre, "grasp"),
                              hands={side: 1.0 for side in SIDES}, force_mode="off", stages=dict(self.stage))
        return TaskOutput("done", arm_targets=dict(self.targets), hands={side: 1.0 for side in SIDES},
                          gaze=point_area(centre, "grasp"), force_mode="off", done=True)

    def _init(self, context: TickContext, centre: np.ndarray | None) -> TaskOutput:
        """Look at the objects with the hands out of the way until they are seen, fresh (IV-D)."""
        s, t, estimate = self.settings, context.time, context.estimate
        if centre is None:
            return TaskOutput("init", failure="the objects to grasp are not known (not seen yet)")
        if t - self.phase_started >= s.init_view_s and context.gaze_arrived and self._objects_seen_now(estimate):
            self._enter("approach", t)
        elif t - self.phase_started > s.init_view_s + s.init_wait_s:
            unseen = [n for n in self.taught.objects
                      if n not in estimate.objects or estimate.objects[n].age > s.object_fresh_s]
            return TaskOutput("init", failure=f"not where last seen: {', '.join(unseen)} (not in the "
                                              f"initialization view for {s.init_wait_s:.0f} s)")
        return TaskOutput("init", gaze=point_area(centre, "initialization"))

    def _servo(self, context: TickContext) -> TaskOutput:
        """Both hands towards their pre-poses, each then on to its grasp pose; close when both are there."""
        s, t, estimate = self.settings, context.time, context.estimate
        areas = {}
        for side in SIDES:
            target = self._target(side, estimate, self.stage[side])
            self.targets[side] = target
            T_hand = estimate.hands[side].T_world_tcp
            position_error = distance(target[:3, 3], T_hand[:3, 3])
            rotation_error = rotation_angle(target[:3, :3], T_hand[:3, :3])
            self.errors[side] = (position_error, rotation_error)
            if self.stage[side] == "pre" and position_error < s.pre_tolerance and \
                    rotation_error < np.radians(s.pre_rotation_deg):
                self.stage[side] = "grasp"
                self.targets[side] = self._target(side, estimate, "grasp")
            areas[side] = (T_hand[:3, 3], self.targets[side][:3, 3])
        phase = "grasp" if all(v == "grasp" for v in self.stage.values()) else "approach"
        if phase != self.phase:
            self._enter(phase, t)
        ready = all(self._at_grasp(side, estimate) for side in SIDES)
        if ready:
            self._enter("close", t)
        gaze = self.attention.plan(t, context.q, areas, context.gaze_arrived)
        return TaskOutput(self.phase, arm_targets=dict(self.targets), gaze=gaze, force_mode="safety",
                          stages=dict(self.stage))

    def _at_grasp(self, side: Side, estimate: Estimate) -> bool:
        s = self.settings
        position_error, rotation_error = self.errors[side]
        hand = estimate.hands[side]
        # A hand that has been seen must have been seen recently; one never seen (open loop) cannot be.
        fresh = hand.fix_time is None or hand.travel < s.fresh_fix_travel
        return (self.stage[side] == "grasp" and position_error < s.grasp_tolerance
                and rotation_error < np.radians(s.grasp_rotation_deg) and fresh)

    def _object_centre(self, estimate: Estimate) -> np.ndarray | None:
        known = [estimate.objects[name] for name in self.taught.objects if name in estimate.objects]
        if not known:
            return None
        return sum(o.position for o in known) / len(known) + _ABOVE_CENTRE
