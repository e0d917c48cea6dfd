"""Decoupled dual-arm manipulation of two held objects: the pour (paper IV-E, eq. 6-7, experiment V-B).

Each hand holds its own object. The object's pose comes from its hand's
estimated pose and the relation taught with the fingers closed (eq. 6; closing
moves the object in the hand by 1-2 cm, see ``dualservo.teaching``):

    T_world_object = T_world_tcp @ T_tcp_object

and each hand's target follows from its object's desired pose (eq. 7):

    T_world_tcp' = T_world_object' @ inv(T_tcp_object)

Here the servo moves the object's frame itself (``control/features.py``,
``HeldObjectFeature``): the arm targets are object poses, and the task says
which hands carry what (``TaskOutput.held``).

The motion, from taught poses (``TaughtTask.poses``):

1. raise: both objects straight up off the counter;
2. bring: the cup (the receiving object) to its taught place before the robot
   (``cup_pour``, in the platform frame), the carton to its taught pose beside
   it (``carton_beside``, in the cup's frame);
3. tip: the carton to ``carton_ready``, its spout over the cup, tipped but not
   yet far enough to pour;
4. tilt: to ``carton_pour``, turning about the point that the two poses share
   (the spout), so that the juice starts to run where the cup is;
   (the carton turns about its spout from the tip on: the spout goes straight
   to the cup, and the rest of the carton swings away from it)
5. pour: held there;
6. untilt: back to ``carton_ready`` about the spout (the last drops fall into
   the cup), then back: upright beside the cup again; then held, and done.

Each motion follows a minimum-jerk profile from where the last one ended; a
phase ends when its motion has and both objects are within ``settle_tolerance``
of its end (or ``settle_timeout_s`` after it). From the tip on, the carton's
targets are relative to the cup *as estimated* (through its hand), so the spout
follows the cup.

Beyond the paper: if the cup is not where it should be (farther than
``cup_tolerance`` from its target) while the carton is tipped, the carton turns
back upright and the task stops with the reason; and when vision sees a held
object move in its hand (its blob against its silhouette at the held pose,
``perception.objects.HeldView``: ``slip_tolerance`` further out than when the
bring began, ``slip_frames`` views in a row), it has slipped: the same.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dualservo.estimation import Estimate
from dualservo.geometry import distance
from dualservo.robot.profile import SIDES, Side
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.motion import Motion, shared_point
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.settings import PourSettings

# phase after the bring: (the carton's end pose, the setting of its duration)
_CARTON_PHASES = {"tip": ("ready", "tip_s"), "tilt": ("pour", "tilt_s"), "pour": ("pour", "pour_s"),
                  "untilt": ("ready", "untilt_s"), "back": ("beside", "tip_s"), "hold": ("beside", "hold_s")}
_NEXT = {"raise": "bring", "bring": "tip", "tip": "tilt", "tilt": "pour", "pour": "untilt", "untilt": "back",
         "back": "hold", "hold": "done"}
_TIPPED = ("tip", "tilt", "pour")  # the phases in which the cup and the grips are watched


class DecoupledPour:
    """Phases: raise, bring, tip, tilt, pour, untilt, back, hold, done."""

    def __init__(self, taught: TaughtTask, settings: PourSettings, platform_pose: Callable[[np.ndarray], np.ndarray],
                 cup: str = "cup", carton: str = "carton") -> None:
        sides = {taught.hand(side).object: side for side in SIDES}
        if set(sides) != {cup, carton}:
            raise ValueError(f"the pour needs one hand on the {cup} and the other on the {carton}")
        self.cup_side, self.carton_side = sides[cup], sides[carton]
        self.cup, self.carton = cup, carton
        self.settings = settings
        self.platform_pose = platform_pose  # T_world_platform from the encoders (odometry)
        self.T_platform_cup = taught.pose("cup_pour")
        self.T_cup_carton = {name: taught.pose(f"carton_{name}") for name in ("beside", "ready", "pour")}
        self.spout = shared_point(self.T_cup_carton["ready"], self.T_cup_carton["pour"])  # the carton turns about it
        self.phase = "raise"
        self.held: dict[Side, np.ndarray] = {}  # T_tcp_object per hand
        in_hand = {side: taught.hand(side).held for side in SIDES}  # T_object_tcp with the fingers closed, if taught
        self.taught_held = {side: (None if pose is None else np.linalg.inv(pose.matrix))
                            for side, pose in in_hand.items()}  # T_tcp_object
        self.started = 0.0
        self.phase_started = 0.0
        self.motions: dict[Side, Motion] = {}
        self.failure: str | None = None
        self.slipped = 0  # new views in a row that saw a held object slipped
        self._checked: dict[str, float] = {}  # per object, the capture time of the last view compared
        self._first_views: dict[str, list[float]] = {}  # per object, its first views of the bring [m]
        self.bring_started = np.inf  # [s]
        self.max_slip = 0.0  # [m] the largest change from the reference seen (for people)
        self.cup_error = 0.0  # [m] the cup's distance from its target now
        self.events: list[tuple[float, str]] = []
        self._q = np.zeros(0)  # the tick's encoder readings (for the platform's pose)
        self._tare = False  # zero the wrist sensors in this tick

    # --- poses -----------------------------------------------------------------------------

    def _held_poses(self, estimate: Estimate) -> dict[Side, np.ndarray]:
        """Eq. (6): each object's pose from its hand's."""
        return {side: estimate.hands[side].T_world_tcp @ self.held[side] for side in SIDES}

    def _begin(self, phase: str, time: float, ends: dict[Side, np.ndarray], duration: float,
               starts: dict[Side, np.ndarray] | None = None, pivot: np.ndarray | None = None) -> None:
        """Start ``phase``: each object from ``starts`` (where its last motion ended) to ``ends``; the carton
        turning about ``pivot`` (its frame's origin unless given)."""
        if starts is None:
            starts = {side: (self.motions[side].end if side in self.motions else ends[side]) for side in SIDES}
        carton_pivot = np.zeros(3) if pivot is None else pivot
        self.motions = {side: Motion(starts[side], ends[side], duration,
                                     carton_pivot if side == self.carton_side else np.zeros(3)) for side in SIDES}
        self.phase = phase
        self.phase_started = time
        self.events.append((time, phase))

    def _begin_carton(self, phase: str, time: float, starts: dict[Side, np.ndarray] | None = None) -> None:
        """A phase after the bring: the cup stays where it was brought, the carton goes to its pose there,
        turning about its spout."""
        pose, duration = _CARTON_PHASES[phase]
        cup_goal = self.motions[self.cup_side].end
        ends = {self.cup_side: cup_goal, self.carton_side: cup_goal @ self.T_cup_carton[pose]}
        self._begin(phase, time, ends, getattr(self.settings, duration), starts, self.spout)

    # --- the task --------------------------------------------------------------------------

    def step(self, context: TickContext) -> TaskOutput:
        t, estimate, s = context.time, context.estimate, self.settings
        self._q = context.q
        if not self.held:
            return self._start(context)
        objects = self._held_poses(estimate)
        targets = {side: self.motions[side].at(t - self.phase_started) for side in SIDES}
        if self.phase in _CARTON_PHASES:
            # the carton's pose relative to the cup, put on the cup as estimated: the spout follows the cup
            relative = np.linalg.solve(self.motions[self.cup_side].end, targets[self.carton_side])
            targets[self.carton_side] = objects[self.cup_side] @ relative
        self.cup_error = distance(objects[self.cup_side][:3, 3], targets[self.cup_side][:3, 3])
        slipped = self._watch_slip(estimate)
        if self.phase in _TIPPED and self.failure is None:
            if self.cup_error > s.cup_tolerance:
                self._stop(t, f"the {self.cup} is {self.cup_error * 1e3:.0f} mm from where it should be: "
                              f"pouring stopped")
            elif slipped is not None:
                self._stop(t, slipped)
        elapsed = t - self.phase_started
        motion_s = next(iter(self.motions.values())).duration
        settled = elapsed >= motion_s and all(
            distance(objects[side][:3, 3], self.motions[side].end[:3, 3]) < s.settle_tolerance for side in SIDES)
        if settled or elapsed >= motion_s + s.settle_timeout_s:
            self._next(t)
        output = self._output(targets, {side: self.motions[side].twist(t - self.phase_started) for side in SIDES})
        if self.phase == "done" and self.failure is not None:
            return TaskOutput(output.phase, arm_targets=output.arm_targets, gaze=output.gaze, hands=output.hands,
                              force_mode=output.force_mode, held=output.held, held_objects=output.held_objects,
                              failure=self.failure)
        return output

    def _start(self, context: TickContext) -> TaskOutput:
        """The fingers have closed: what each hand holds (eq. 6), as taught with the fingers closed; untaught, from
        the objects' last visual fix (before the fingers moved them)."""
        estimate, t = context.estimate, context.time
        objects = {self.cup_side: self.cup, self.carton_side: self.carton}
        for side in SIDES:
            taught = self.taught_held[side]
            if taught is not None:
                self.held[side] = taught
                continue
            T_hand = np.array(estimate.hands[side].T_world_tcp)
            self.held[side] = np.linalg.solve(T_hand, np.array(estimate.objects[objects[side]].T_world_object))
        self.started = t
        poses = self._held_poses(estimate)
        up = np.eye(4)
        up[2, 3] = self.settings.raise_height
        self._begin("raise", t, {side: up @ poses[side] for side in SIDES}, self.settings.raise_s, starts=poses)
        return self._output({side: self.motions[side].at(0.0) for side in SIDES})

    def _next(self, time: float) -> None:
        following = _NEXT[self.phase]
        if following == "bring":
            self.bring_started = time
            self._tare = True  # the objects hang in the hands now: their weight is the sensors' new zero
            T_world_cup = self.platform_pose(self._q) @ self.T_platform_cup
            self._begin("bring", time, {self.cup_side: T_world_cup,
                                        self.carton_side: T_world_cup @ self.T_cup_carton["beside"]},
                        self.settings.bring_s)
        elif following == "done":
            self.phase = "done"
        else:
            self._begin_carton(following, time)

    def _stop(self, time: float, why: str) -> None:
        """Break the pour off: from where the carton is now, tilted back (if it pours) and upright beside the cup,
        then stop with ``why``."""
        self.failure = why
        self.events.append((time, f"stopped: {why}"))
        now = {side: self.motions[side].at(time - self.phase_started) for side in SIDES}
        self._begin_carton("back" if self.phase == "tip" else "untilt", time, starts=now)

    def _watch_slip(self, estimate: Estimate) -> str | None:
        """A held object slipping: ``slip_frames`` new views in a row (``estimate.held``) in which it sticks out of
        where its hand holds it ``slip_tolerance`` further than in the first ``slip_reference_views`` views of the
        bring (lifting, the fingers settle on it: the cup sinks about a centimetre). Each view counts once."""
        worst, name = 0.0, ""
        fresh = False
        for obj in (self.cup, self.carton):
            view = estimate.held.get(obj)
            if view is None or view.capture_time <= self._checked.get(obj, -np.inf):
                continue
            self._checked[obj] = view.capture_time
            if view.capture_time < self.bring_started:
                continue
            first = self._first_views.setdefault(obj, [])
            if len(first) < self.settings.slip_reference_views:
                first.append(view.outside_m)
                continue
            fresh = True
            gap = view.outside_m - float(np.median(first))
            if gap > worst:
                worst, name = gap, obj
        if not fresh:
            return None
        self.max_slip = max(self.max_slip, worst)
        self.slipped = self.slipped + 1 if worst > self.settings.slip_tolerance else 0
        if self.slipped >= self.settings.slip_frames:
            return (f"the {name} slipped in its hand: seen {worst * 1e3:.0f} mm further out of where the hand holds "
                    f"it than when it was lifted, {self.slipped} views in a row")
        return None

    def grip_offsets(self) -> dict[str, float]:
        """[m] per held object, how far vision saw it sticking out of where its hand holds it when the bring began
        (its reference for slips); for people."""
        return {name: float(np.median(views)) for name, views in self._first_views.items() if views}

    def _output(self, targets: dict[Side, np.ndarray], twists: dict[Side, np.ndarray] | None = None) -> TaskOutput:
        """The targets with their motions' twists as feedforward. While raising, the wrist sensors feel the
        objects' weight come off the counter: force safety starts once they hang in the hands, and the sensors
        are zeroed then."""
        centre = (targets[self.cup_side][:3, 3] + targets[self.carton_side][:3, 3]) / 2
        tare, self._tare = (frozenset(SIDES) if self._tare else frozenset()), False
        return TaskOutput(self.phase, arm_targets=dict(targets), gaze=point_area(centre, "objects"),
                          hands={side: 1.0 for side in SIDES}, force_mode="off" if self.phase == "raise" else "safety",
                          held=dict(self.held), held_objects={self.cup_side: self.cup, self.carton_side: self.carton},
                          tare=tare, feedforward=dict(twists or {}),
                          done=self.phase == "done" and self.failure is None)
