"""Bimanual visual servoing for grasping (paper IV-D, Fig. 4 and 5), with a way back when it goes wrong.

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

Beyond the paper: each hand on its way is watched (``tasks/progress.py``). A
stuck hand (no progress, pushed back, or touching things while its object goes
unseen) makes both hands back off, look again and, if need be, stand elsewhere
(``tasks/recovery.py``); then the grasp starts over.
After ``recovery.attempts`` tries the task stops and says what happened each time.
"""

from __future__ import annotations

import numpy as np

from dualservo.estimation import Estimate
from dualservo.gaze import AttentionPlanner
from dualservo.geometry import distance, rotation_angle
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.tasks.approach import PlatformApproach
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.clearing import clearing_waypoints
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.progress import HandClosure, ProgressMonitor, Settle, Stuck, step_aside
from dualservo.tasks.reach import PlatformPlanner
from dualservo.tasks.recovery import PHASES as RECOVERY_PHASES
from dualservo.tasks.recovery import Recovery
from dualservo.tasks.settings import GraspSettings

_ABOVE_CENTRE = np.array([0.0, 0.0, 0.05])  # [m] the objects' centre is looked at this far above their origins


class BimanualGrasp:
    """Phases: init, approach (pre), grasp, close, done; after a stuck hand: retreat, relook (and reposition, if
    the object went out of reach), approach again."""

    def __init__(self, taught: TaughtTask, settings: GraspSettings, attention: AttentionPlanner,
                 reach: PlatformPlanner | None = None, profile: RobotProfile | None = None,
                 platform: PlatformApproach | None = None) -> None:
        self.taught = taught
        joints = profile.index(profile.platform.joints) if profile is not None else None
        self.recovery = Recovery(taught, settings, reach, joints, platform)
        self.closure = HandClosure(profile) if profile is not None else None  # to tell a grasp from a miss
        self.settings = settings
        self.attention = attention
        self.phase = "init"
        self.started: float | None = None
        self.phase_started = 0.0
        self.stage: dict[Side, str] = {side: "pre" for side in SIDES}
        self.errors: dict[Side, tuple[float, float]] = {side: (np.inf, np.inf) for side in SIDES}
        self.targets: dict[Side, np.ndarray] = {}
        self.monitors = {side: ProgressMonitor(settings.recovery) for side in SIDES}
        self.settle = Settle(settings.grasp_settled, settings.settle_s)
        self.attempt = 1
        self.attempt_started = 0.0
        self.history: list[str] = []  # what went wrong in each attempt that ended in backing off
        self.sidestep = {side: np.zeros(3) for side in SIDES}  # [m] added to a hand's targets after a push
        # waypoints of a hand that starts low in front of the counter, before its pre-pose (stage "clear")
        self.clearing: dict[Side, list[np.ndarray]] = {side: [] for side in SIDES}

    def _enter(self, phase: str, time: float) -> None:
        self.phase = phase
        self.phase_started = time

    def _objects_seen(self, estimate: Estimate, since: float = -np.inf) -> bool:
        """Every object seen just now (not only predicted), and located by a frame captured after ``since`` (a
        view a hand may hide confirms a track but does not locate it: a pushed object is found again)."""
        fresh = self.settings.object_fresh_s
        return all(name in estimate.objects and estimate.objects[name].age <= fresh
                   and estimate.objects[name].localized > since for name in self.taught.objects)

    def _target(self, side: Side, estimate: Estimate, stage: str) -> np.ndarray:
        if stage == "clear":
            return self.clearing[side][0].copy()
        hand = self.taught.hand(side)
        T = estimate.objects[hand.object].T_world_object @ (hand.pre if stage == "pre" else hand.grasp).matrix
        T[:3, 3] += self.sidestep[side]
        return T

    def step(self, context: TickContext) -> TaskOutput:
        s = self.settings
        t = context.time
        if self.started is None:
            self.started = self.phase_started = t
        estimate = context.estimate
        centre = self._object_centre(estimate)
        if self.phase == "init":
            return self._init(context, centre)
        if self.phase in ("approach", "grasp"):
            if t - self.attempt_started > s.timeout_s:
                remaining = ", ".join(f"{side} {self.errors[side][0] * 1e3:.0f} mm" for side in SIDES)
                return self._back_off(context, f"not at the grasp poses after {s.timeout_s:.0f} s ({remaining})")
            return self._servo(context)
        assert centre is not None  # objects once seen stay tracked
        if self.phase in RECOVERY_PHASES:
            return self._recover(context, centre)
        if self.phase == "close":
            if t - self.phase_started >= s.close_s:
                empty = self.closure.empty(context.q, s.recovery.empty_closure) if self.closure else None
                if empty:
                    return self._back_off(context, empty)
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
        if t - self.phase_started >= s.init_view_s and context.gaze_arrived and self._objects_seen(estimate):
            self._start_attempt(context)
        elif t - self.phase_started > s.init_view_s + s.init_wait_s:
            unseen = [n for n in self.taught.objects
                      if n not in estimate.objects or estimate.objects[n].age > s.object_fresh_s]
            return TaskOutput("init", failure=f"not where last seen: {', '.join(unseen)} (not in the "
                                              f"initialization view for {s.init_wait_s:.0f} s)")
        return TaskOutput("init", gaze=point_area(centre, "initialization"))

    def _servo(self, context: TickContext) -> TaskOutput:
        """Both hands towards their pre-poses, each then on to its grasp pose; close when both are there."""
        s, t, estimate = self.settings, context.time, context.estimate
        moved = [name for name in self.taught.objects
                 if estimate.objects[name].contradictions >= s.recovery.contradictions]
        if moved:
            return self._back_off(context, f"{', '.join(moved)} seen away from where it was tracked: moved?")
        areas = {}
        for side in SIDES:
            target = self._target(side, estimate, self.stage[side])
            self.targets[side] = target
            T_hand = estimate.hands[side].T_world_tcp
            position_error = distance(target[:3, 3], T_hand[:3, 3])
            rotation_error = rotation_angle(target[:3, :3], T_hand[:3, :3])
            self.errors[side] = (position_error, rotation_error)
            if self.stage[side] == "clear" and position_error < s.pre_tolerance:
                self.clearing[side].pop(0)
                self._next(side, "clear" if self.clearing[side] else "pre", estimate, T_hand, t)
            elif self.stage[side] == "pre" and position_error < s.pre_tolerance and \
                    rotation_error < np.radians(s.pre_rotation_deg):
                self._next(side, "grasp", estimate, T_hand, t)
            elif not self._at_grasp(side, estimate):
                stuck = self._watch(context, side, position_error)
                if stuck is not None:
                    self.sidestep[side], aside = step_aside(self.sidestep[side], stuck, s.recovery)
                    return self._back_off(context, f"{side} hand {stuck.reason}{aside}")
            areas[side] = (T_hand[:3, 3], self.targets[side][:3, 3])
        phase = "grasp" if all(v == "grasp" for v in self.stage.values()) else "approach"
        if phase != self.phase:
            self._enter(phase, t)
        ready = all(self._at_grasp(side, estimate) for side in SIDES)
        if self.settle(t, ready, max(error for error, _ in self.errors.values())):
            self._enter("close", t)
        gaze = self.attention.plan(t, context.q, areas, context.gaze_arrived)
        return TaskOutput(self.phase, arm_targets=dict(self.targets), gaze=gaze, force_mode="safety",
                          stages=dict(self.stage))

    def _next(self, side: Side, stage: str, estimate: Estimate, T_hand: np.ndarray, time: float) -> None:
        """The hand reached its target: on to ``stage``'s, watched afresh."""
        self.stage[side] = stage
        self.targets[side] = target = self._target(side, estimate, stage)
        self.errors[side] = (distance(target[:3, 3], T_hand[:3, 3]), rotation_angle(target[:3, :3], T_hand[:3, :3]))
        self.monitors[side].reset(time)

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

    def _plan_clearing(self, context: TickContext) -> None:
        """Waypoints for the hands that start this attempt low in front of the counter (``tasks/clearing.py``)."""
        centre = self._object_centre(context.estimate)
        if context.table is None or centre is None:
            return
        top = float(np.median([context.estimate.objects[n].T_world_object[2, 3] for n in self.taught.objects]))
        for side in SIDES:
            waypoints = clearing_waypoints(context.estimate.hands[side].T_world_tcp, context.table, centre, top,
                                           self.settings)
            if waypoints:
                self.clearing[side], self.stage[side] = waypoints, "clear"

    def _start_attempt(self, context: TickContext) -> None:
        time = context.time
        self._enter("approach", time)
        self.attempt_started = time
        self.stage = {side: "pre" for side in SIDES}
        self.clearing = {side: [] for side in SIDES}
        self._plan_clearing(context)
        for monitor in self.monitors.values():
            monitor.reset(time)

    def _watch(self, context: TickContext, side: Side, position_error: float) -> Stuck | None:
        """The hand's progress towards its current target (None: it is getting there)."""
        hand = context.estimate.hands[side]
        tracked = context.estimate.objects[self.taught.hand(side).object]
        return self.monitors[side].update(context.time, position_error, self.targets[side][:3, 3], hand.position,
                                          context.forces[side], tracked.age, free=self.stage[side] != "grasp")

    def _back_off(self, context: TickContext, what: str) -> TaskOutput:
        """A hand is stuck: retreat and look again, or, after the last attempt, stop and say why."""
        self.history.append(f"attempt {self.attempt}: {what}")
        recovery = self.settings.recovery
        if self.attempt >= recovery.attempts:
            objects = ", ".join(self.taught.objects)
            return TaskOutput(self.phase, failure=f"grasp given up after {self.attempt} attempts, each ending in a "
                                                  f"back-off and a new look at the {objects}: "
                                                  + "; ".join(self.history))
        self.attempt += 1
        self.recovery.begin(context, self.history[-1])
        self._enter("retreat", context.time)
        self.stage = {side: "pre" for side in SIDES}
        centre = self._object_centre(context.estimate)
        assert centre is not None
        return self._recover(context, centre)

    def _recover(self, context: TickContext, centre: np.ndarray) -> TaskOutput:
        """Retreat, relook, reposition (``tasks/recovery.py``); then the next attempt, from the pre-poses."""
        estimate = context.estimate
        out = self.recovery.step(context, centre, lambda since: self._objects_seen(estimate, since),
                                 lambda side, stage: self._target(side, estimate, stage))
        if out is None:
            self._start_attempt(context)
            return self._servo(context)
        self.phase = out.phase
        self.targets = dict(self.recovery.targets)
        return out
