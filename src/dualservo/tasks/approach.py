"""Finding the objects and driving the platform to where both hands reach them (paper III-C, V-A).

First the gaze sweeps the workspace until every object the task needs has been
located (and says so when it has not). Then the platform servos to a pose from
which both hands reach their pre- and grasp poses on the nominal model, clear of
the counter's front edge (``tasks/reach.py``); first choice is the pose that
shows the object as it stood when the grasp was taught. That pose is kept
relative to the object and recomputed from every new visual estimate, so
odometry drift is corrected as the robot drives; it is chosen again when the
object's estimate moves or the counter's edge is seen elsewhere. A grasp that no
platform pose allows is reported at once, unless the object is still far (its
estimate rough): then the platform drives to the candidate that came closest and
plans again there, for good. An object that
goes unseen for a while although the gaze is on it is not where the track says:
the platform stops and the search starts again. (Unseen means looked for in
frames the gaze gate let through: while the platform turns, no frame passes,
and the track's prediction carries the drive.)
"""

from __future__ import annotations

import numpy as np

from dualservo.gaze import GazeSearch
from dualservo.geometry import planar_pose, wrap_angle, yaw
from dualservo.model.nominal import NominalModel
from dualservo.perception.table import TableEstimate
from dualservo.robot.profile import SIDES, Side
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.reach import PlatformPlanner
from dualservo.tasks.settings import ApproachSettings


class PlatformApproach:
    """Phases: search, drive, done."""

    def __init__(self, nominal: NominalModel, taught: TaughtTask, settings: ApproachSettings, search: GazeSearch,
                 tolerance: float = 0.015, yaw_tolerance_deg: float = 1.5) -> None:
        profile = nominal.profile
        self.taught = taught
        self.settings = settings
        self.search = search
        self.planner = PlatformPlanner(nominal, settings.reach)
        self._planned_at: np.ndarray | None = None  # the anchor object's pose when the goal was chosen
        self._planned_table: TableEstimate | None = None
        self._object_platform = np.eye(4)  # the platform's goal in the anchor object's frame
        self.tolerance = tolerance
        self.yaw_tolerance = np.radians(yaw_tolerance_deg)
        self.platform = profile.index(profile.platform.joints)
        self.phase = "search"
        self.started: float | None = None
        self.target: np.ndarray | None = None
        self.relocations = 0  # times an object was lost while driving and searched for again
        self.provisional = False  # the goal is the closest candidate of a plan that found none, made from afar

    def restart(self) -> None:
        """Drive again, to a goal chosen afresh (the objects were found elsewhere after the platform had arrived)."""
        self.phase = "drive"
        self.started = None
        self._planned_at = None

    def _known(self, context: TickContext) -> bool:
        """Every object the task needs seen just now (not only predicted from an old sighting)."""
        objects = context.estimate.objects
        return all(name in objects and objects[name].age <= self.settings.fresh_s for name in self.taught.objects)

    def _lost(self, context: TickContext) -> list[str]:
        objects = context.estimate.objects
        return [name for name in self.taught.objects if objects[name].misses >= self.settings.lost_after_frames]

    def hand_targets(self, context: TickContext) -> dict[Side, tuple[np.ndarray, np.ndarray]]:
        """(T_world_pre, T_world_grasp) of each hand for the objects' estimates (eq. 3)."""
        objects = context.estimate.objects
        return {side: self.taught.targets(side, objects[self.taught.hand(side).object].T_world_object)
                for side in SIDES}

    def _anchor(self, context: TickContext) -> np.ndarray:
        """(4, 4) the pose of the object the platform's goal is tied to."""
        return context.estimate.objects[self.taught.objects[0]].T_world_object

    def _replan(self, context: TickContext, targets: dict[Side, tuple[np.ndarray, np.ndarray]]) -> str | None:
        """Choose the platform's goal again if the objects or the counter's edge changed; a failure, if any."""
        anchor = self._anchor(context)
        if self._planned_at is not None and self._same_edge(context.table):
            moved = float(np.linalg.norm(anchor[:3, 3] - self._planned_at[:3, 3]))
            turned = abs(wrap_angle(yaw(anchor) - yaw(self._planned_at)))
            if moved < self.settings.replan_distance and turned < np.radians(self.settings.replan_yaw_deg):
                return None
        plan = self.planner.plan(targets, self.taught.approach,
                                 np.radians(self.taught.approach_yaw_deg), yaw(anchor), context.table, context.q)
        self._planned_at, self._planned_table = np.array(anchor), context.table
        far = float(np.linalg.norm(anchor[:2, 3] - context.q[self.platform][:2])) > self.settings.confirm_distance
        self.provisional = plan.pose is None and plan.nearest is not None and far
        if self.provisional:
            assert plan.nearest is not None
            self._object_platform = np.linalg.solve(anchor, planar_pose(*plan.nearest))
            return None
        if plan.pose is None:
            objects = ", ".join(self.taught.objects)
            side, short = plan.worst
            if side is None:
                return (f"the {objects} stands too far behind the counter's edge: every platform pose from which "
                        f"the hands would reach it ({plan.blocked_by_counter} tried) overlaps the counter")
            return (f"no platform pose lets both hands reach their grasps on the {objects}: from the best of "
                    f"{plan.tried} poses the {side} hand stays {short * 1e3:.0f} mm short on the nominal model "
                    f"({plan.blocked_by_counter} more overlap the counter)")
        self._object_platform = np.linalg.solve(anchor, planar_pose(*plan.pose))
        return None

    def _same_edge(self, table: TableEstimate | None) -> bool:
        """The counter's edge as when the goal was chosen: the same estimate, or (with ``replan_edge_distance``
        positive) one within that distance and ``replan_yaw_deg`` of it."""
        planned = self._planned_table
        if table is planned:
            return True
        limit = self.settings.replan_edge_distance
        if table is None or planned is None or limit <= 0:
            return False
        normal = np.array([-np.sin(planned.yaw), np.cos(planned.yaw)])
        offset = abs(float(normal @ (table.point[:2] - planned.point[:2])))
        return offset < limit and abs(wrap_angle(table.yaw - planned.yaw)) < np.radians(self.settings.replan_yaw_deg)

    def platform_target(self, context: TickContext) -> np.ndarray:
        """(3,) x, y, yaw in W: the planned pose relative to the object, for the object's latest estimate."""
        T = self._anchor(context) @ self._object_platform
        return np.array([T[0, 3], T[1, 3], yaw(T)])

    def step(self, context: TickContext) -> TaskOutput:
        t = context.time
        if self.started is None:
            self.started = t
        if t - self.started > self.settings.timeout_s:
            return TaskOutput(self.phase, failure=f"approach not completed within {self.settings.timeout_s:.0f} s")
        if self.phase == "drive" and self._lost(context):
            self.phase = "search"
            self.search.restart()
            self.relocations += 1
        if self.phase == "search":
            if self._known(context):
                self.phase = "drive"
            else:
                return self._search(context)
        targets = self.hand_targets(context)
        failure = self._replan(context, targets)
        if failure is not None:
            return TaskOutput("drive", failure=failure)
        centre = np.mean([T[1][:3, 3] for T in targets.values()], axis=0)
        arrived = self._arrived(context)
        if arrived and self.provisional:  # near now: plan again, for good
            self._planned_at = None
            failure = self._replan(context, targets)
            if failure is not None:
                return TaskOutput("drive", failure=failure + " (planned again from close by)")
            arrived = self._arrived(context)
        if arrived:
            self.phase = "done"
        gaze = point_area(centre, "objects")
        if self.phase == "done":
            return TaskOutput("drive", gaze=gaze, done=True)
        return TaskOutput("drive", gaze=gaze, platform_target=self.target, wants_table=True)

    def _arrived(self, context: TickContext) -> bool:
        self.target = self.platform_target(context)
        pose = context.q[self.platform]
        return bool(np.linalg.norm(self.target[:2] - pose[:2]) < self.tolerance
                    and abs(wrap_angle(self.target[2] - pose[2])) < self.yaw_tolerance)

    def _search(self, context: TickContext) -> TaskOutput:
        status = self.search.status()
        if status.exhausted:
            objects = context.estimate.objects
            missing = [n for n in self.taught.objects if n not in objects or objects[n].age > self.settings.fresh_s]
            again = f" (lost {self.relocations}x while driving)" if self.relocations else ""
            return TaskOutput("search", failure=f"searched the workspace; not found: {', '.join(missing)}{again}")
        assert status.point is not None
        self.search.dwell(context.gaze_arrived, context.time, self.settings.search_dwell_s)
        return TaskOutput("search", gaze=point_area(status.point, "search"))
