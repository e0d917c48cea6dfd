"""The way back after a stuck hand (beyond the paper): retreat, look again, withdraw, stand elsewhere.

Both hands back off the way they came, by the pre-pose's distance along the
approach direction (*retreat*); the gaze then rests on the initialization view
with the hands out of the way until every object has been seen again (*relook*:
a pushed object is re-localized, not trusted where it was). Objects still
unseen after a first look (a hand that backed off may still hide part of one
in both eyes) make the hands withdraw sideways, away from the objects, and the
look starts over once. An object seen again out of reach from where the
platform stands (pushed away) makes the platform drive again, as it did to get
here (``tasks/approach.py``), with the hands held still in the world
(*reposition*); then the objects are looked at once more. Then the grasp task
starts its next attempt. All the while the hands give way to a lighter touch than
in the task (force mode ``release``): a hand that backs off caught under a handle
drops free of it instead of dragging the object back with it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dualservo.geometry import distance
from dualservo.robot.profile import SIDES, Side
from dualservo.tasks.approach import PlatformApproach
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.reach import PlatformPlanner
from dualservo.tasks.settings import GraspSettings

PHASES = ("retreat", "relook", "reposition")
_AROUND = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.7, 0.0, 0.0], [-0.7, 0.0, 0.0], [0.0, 0.0, 0.0]])

Seen = Callable[[float], bool]  # every object seen, fresh, in a frame captured after the given time
Target = Callable[[Side, str], np.ndarray]  # (4, 4) a hand's target for its "pre" or "grasp" stage, as tracked


class Recovery:
    """One back-off at a time: :meth:`begin` it, then :meth:`step` until it returns None (try again)."""

    def __init__(self, taught: TaughtTask, settings: GraspSettings, reach: PlatformPlanner | None = None,
                 platform: np.ndarray | None = None, drive: PlatformApproach | None = None) -> None:
        self.taught = taught
        self.settings = settings
        self.reach = reach  # to check, before trying again, that the grasps are in reach from here ...
        self.platform = platform  # ... with the platform's joint indices
        self.drive = drive  # to stand elsewhere when they are not (None: that is a safe stop)
        self.phase = "retreat"
        self.phase_started = 0.0
        self.targets: dict[Side, np.ndarray] = {}
        self.why = ""  # what made the grasp back off
        self.withdrawn = False  # the hands have withdrawn further from the objects
        self.repositioned = False  # the platform has driven again

    def _enter(self, phase: str, time: float) -> None:
        self.phase, self.phase_started = phase, time

    def begin(self, context: TickContext, why: str) -> None:
        self.why = why
        self.withdrawn = self.repositioned = False
        self._enter("retreat", context.time)
        self.targets = {side: self._retreat_pose(context, side) for side in SIDES}

    def _retreat_pose(self, context: TickContext, side: Side) -> np.ndarray:
        """Where the hand is, moved back the way it came: by the taught grasp-to-pre-pose displacement."""
        hand = self.taught.hand(side)
        T_object = context.estimate.objects[hand.object].T_world_object
        T = np.array(context.estimate.hands[side].T_world_tcp)
        T[:3, 3] += (T_object @ hand.pre.matrix)[:3, 3] - (T_object @ hand.grasp.matrix)[:3, 3]
        return T

    def _withdrawn_pose(self, context: TickContext, side: Side, centre: np.ndarray) -> np.ndarray:
        """The retreat pose moved ``recovery.withdraw`` further from the objects' centre, horizontally (along the
        way back when the hand is right above the centre)."""
        T = np.array(self.targets[side])
        away = T[:3, 3] - centre
        away[2] = 0.0
        if float(np.linalg.norm(away)) < 1e-3:
            away = self._retreat_pose(context, side)[:3, 3] - context.estimate.hands[side].position
        norm = float(np.linalg.norm(away))
        if norm > 1e-9:
            T[:3, 3] += self.settings.recovery.withdraw * away / norm
        return T

    def step(self, context: TickContext, centre: np.ndarray, seen: Seen, target: Target) -> TaskOutput | None:
        """What to command while recovering; None once the objects were seen again and are in reach."""
        s, t, estimate = self.settings, context.time, context.estimate
        if self.phase == "reposition":
            return self._reposition(context)
        if self.phase == "retreat":
            back = all(distance(self.targets[side][:3, 3], estimate.hands[side].position) < s.pre_tolerance
                       for side in SIDES)
            if back or t - self.phase_started > s.recovery.retreat_timeout_s:
                self._enter("relook", t)
        elif t - self.phase_started >= s.init_view_s and context.gaze_arrived and seen(self.phase_started):
            out_of_reach = self._out_of_reach(context, target)
            if out_of_reach is not None and self.drive is not None and not self.repositioned:
                self.repositioned = True
                self.drive.restart()
                self._enter("reposition", t)
                return self._reposition(context)
            if out_of_reach is not None:
                return TaskOutput(self.phase, failure=out_of_reach)
            return None
        elif not self.withdrawn and t - self.phase_started >= 2 * s.init_view_s:
            # not seen where they were, from here: a hand may hide part of them; move the hands further away first
            self.withdrawn = True
            self.targets = {side: self._withdrawn_pose(context, side, centre) for side in SIDES}
            self._enter("relook", t)
        elif t - self.phase_started > s.recovery.relook_s:
            return TaskOutput(self.phase, failure=f"after backing off ({self.why}), the objects were not "
                                                  f"seen again within {s.recovery.relook_s:.0f} s of withdrawing "
                                                  f"the hands {s.recovery.withdraw * 1e3:.0f} mm further")
        looking = t - self.phase_started - 2 * s.init_view_s  # not seen where they were: look around there
        if self.phase == "relook" and looking > 0:
            centre = centre + s.recovery.look_around * _AROUND[int(looking / s.init_view_s) % len(_AROUND)]
        return TaskOutput(self.phase, arm_targets=dict(self.targets), gaze=point_area(centre, "initialization"),
                          force_mode="release", stages={side: "pre" for side in SIDES})

    def _reposition(self, context: TickContext) -> TaskOutput:
        """The platform drives to where both hands reach the objects, the hands held still in the world; then the
        objects are looked at again before the next attempt."""
        drive = self.drive
        assert drive is not None
        out = drive.step(context)
        if out.failure is not None:
            return TaskOutput("reposition", failure=f"after backing off ({self.why}) the "
                                                    f"{', '.join(self.taught.objects)} was out of reach, and the "
                                                    f"platform could not stand anywhere better: {out.failure}")
        if out.done:
            self._enter("relook", context.time)  # hands stay withdrawn: no second withdrawal
        return TaskOutput("reposition", arm_targets=dict(self.targets), gaze=out.gaze,
                          platform_target=out.platform_target, wants_table=out.wants_table, force_mode="release",
                          stages={side: "pre" for side in SIDES})

    def _out_of_reach(self, context: TickContext, target: Target) -> str | None:
        """Why the next attempt cannot succeed from where the platform stands (the object moved away), if so."""
        if self.reach is None or self.platform is None:
            return None
        targets = {side: (target(side, "pre"), target(side, "grasp")) for side in SIDES}
        short = self.reach.unreachable_from(context.q[self.platform], targets, context.q)
        if short is None:
            return None
        return (f"after backing off ({self.why}) the {', '.join(self.taught.objects)} was found out of "
                f"reach from where the platform stands: the {short[0]} hand would stay {short[1] * 1e3:.0f} mm short")
