"""Finding the objects and driving the platform to where both hands reach them (paper III-C, V-A).

First the gaze sweeps the workspace until every object the task needs has been
located (and says so when it has not). Then the platform servos to a pose
offset from the centre of both hands' grasp targets, its heading square to the
counter's front edge, not to the object: the arms' redundancy takes up the
object's own orientation later. The target is recomputed from every new visual
estimate, so odometry drift is corrected as the robot drives. An object that
goes unseen for a while although the gaze is on it is not where the track says:
the platform stops and the search starts again. (Unseen means looked for in
frames the gaze gate let through: while the platform turns, no frame passes,
and the track's prediction carries the drive.)
"""

from __future__ import annotations

import numpy as np

from dualservo.gaze import GazeSearch
from dualservo.geometry import wrap_angle
from dualservo.robot.profile import SIDES, RobotProfile
from dualservo.tasks.base import TaskOutput, TickContext, point_area
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.settings import ApproachSettings


class PlatformApproach:
    """Phases: search, drive, done."""

    def __init__(self, profile: RobotProfile, taught: TaughtTask, settings: ApproachSettings, search: GazeSearch,
                 tolerance: float = 0.015, yaw_tolerance_deg: float = 1.5) -> None:
        self.taught = taught
        self.settings = settings
        self.search = search
        self.tolerance = tolerance
        self.yaw_tolerance = np.radians(yaw_tolerance_deg)
        self.platform = profile.index(profile.platform.joints)
        self.phase = "search"
        self.started: float | None = None
        self.looked_since: float | None = None
        self.target: np.ndarray | None = None
        self.relocations = 0  # times an object was lost while driving and searched for again

    def _known(self, context: TickContext) -> bool:
        """Every object the task needs seen just now (not only predicted from an old sighting)."""
        objects = context.estimate.objects
        return all(name in objects and objects[name].age <= self.settings.fresh_s for name in self.taught.objects)

    def _lost(self, context: TickContext) -> list[str]:
        objects = context.estimate.objects
        return [name for name in self.taught.objects if objects[name].misses >= self.settings.lost_after_frames]

    def grasp_centre(self, context: TickContext) -> np.ndarray:
        """Centre of both hands' grasp targets (eq. 3), W."""
        objects = context.estimate.objects
        centres = [self.taught.targets(side, objects[self.taught.hand(side).object].T_world_object)[1][:3, 3]
                   for side in SIDES]
        return np.mean(centres, axis=0)

    def platform_target(self, context: TickContext, centre: np.ndarray) -> np.ndarray:
        """(3,) x, y, yaw in W: the grasp ``centre`` at ``taught.approach`` in the platform frame."""
        pose = context.q[self.platform]
        towards = np.arctan2(centre[1] - pose[1], centre[0] - pose[0])
        heading = towards
        if context.table is not None:  # square to the counter: its edge's normal on the object's side
            normal = context.table.yaw + np.pi / 2
            if np.cos(wrap_angle(normal - towards)) < 0:
                normal += np.pi
            if abs(wrap_angle(normal - towards)) < np.radians(self.settings.counter_normal_tolerance_deg):
                heading = normal
        c, s = np.cos(heading), np.sin(heading)
        ax, ay = self.taught.approach
        return np.array([centre[0] - (c * ax - s * ay), centre[1] - (s * ax + c * ay), wrap_angle(heading)])

    def step(self, context: TickContext) -> TaskOutput:
        t = context.time
        if self.started is None:
            self.started = t
        if t - self.started > self.settings.timeout_s:
            return TaskOutput(self.phase, failure=f"approach not completed within {self.settings.timeout_s:.0f} s")
        if self.phase == "drive" and self._lost(context):
            self.phase = "search"
            self.search.restart()
            self.looked_since = None
            self.relocations += 1
        if self.phase == "search":
            if self._known(context):
                self.phase = "drive"
            else:
                return self._search(context)
        centre = self.grasp_centre(context)
        self.target = self.platform_target(context, centre)
        pose = context.q[self.platform]
        arrived = bool(np.linalg.norm(self.target[:2] - pose[:2]) < self.tolerance
                       and abs(wrap_angle(self.target[2] - pose[2])) < self.yaw_tolerance)
        if arrived:
            self.phase = "done"
        gaze = point_area(centre, "objects")
        if self.phase == "done":
            return TaskOutput("drive", gaze=gaze, done=True)
        return TaskOutput("drive", gaze=gaze, platform_target=self.target, wants_table=True)

    def _search(self, context: TickContext) -> TaskOutput:
        status = self.search.status()
        if status.exhausted:
            objects = context.estimate.objects
            missing = [n for n in self.taught.objects if n not in objects or objects[n].age > self.settings.fresh_s]
            again = f" (lost {self.relocations}x while driving)" if self.relocations else ""
            return TaskOutput("search", failure=f"searched the workspace; not found: {', '.join(missing)}{again}")
        assert status.point is not None
        if context.gaze_arrived:
            if self.looked_since is None:
                self.looked_since = context.time
            elif context.time - self.looked_since >= self.settings.search_dwell_s:
                self.search.next()
                self.looked_since = None
        return TaskOutput("search", gaze=point_area(status.point, "search"))
