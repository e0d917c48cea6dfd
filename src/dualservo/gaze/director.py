"""The gaze of one controller: where the head looks, whether it has arrived, and which frames count (IV-A).

A task asks for an :class:`~dualservo.gaze.attention.AreaOfInterest`; the
director solves the fixation IK for it (again only when the point or the
platform has moved noticeably, the IK being the costly part), drives the head
towards it with the velocity law, and records the commanded gaze speed for the
update gate, which drops frames captured while the gaze turned fast.
"""

from __future__ import annotations

import numpy as np

from dualservo.gaze.attention import AreaOfInterest
from dualservo.gaze.controller import HeadVelocityController
from dualservo.gaze.gating import UpdateGate
from dualservo.gaze.ik import FixationIK
from dualservo.gaze.settings import GazeSettings
from dualservo.geometry import distance
from dualservo.robot.profile import RobotProfile


class GazeDirector:
    def __init__(self, profile: RobotProfile, ik: FixationIK, settings: GazeSettings) -> None:
        self.settings = settings
        self.ik = ik
        self.head = HeadVelocityController(profile, settings.gain)
        self.gate = UpdateGate(settings.update_speed_limit, settings.settle_s)
        head = profile.head
        self._gaze = profile.index(head.gaze_joints)  # the joints that turn the line of sight
        self._head = profile.index(head.joints)
        self._platform = profile.selector(profile.platform.joints)
        self._fixation_q: np.ndarray | None = None
        self._solved_for: tuple[np.ndarray, np.ndarray] | None = None  # (point, platform pose)
        self._velocity = np.zeros(profile.nq)
        self._gaze_speed = np.zeros(self._gaze.size + 1)  # the line of sight's joints, then the platform's turn
        self._arrive_tolerance = np.radians(settings.arrive_tolerance_deg)
        self._refixate_yaw = np.radians(settings.refixate_yaw_deg)

    def allows(self, capture_time: float) -> bool:
        """A frame captured at ``capture_time`` may update the estimates: the gaze was slow then."""
        return self.gate.allows(capture_time)

    def wants_frames(self, until: float) -> bool:
        """Frames captured by ``until`` under the commands recorded so far will pass the update gate (the gate only
        gets more permissive as older fast commands fall out of its window)."""
        return self.gate.would_allow(until)

    def arrived(self, q: np.ndarray, now: float) -> bool:
        """The gaze is at the fixation last asked for and has been slow for the settle time."""
        if self._fixation_q is None:
            return False
        s = self.settings
        close = np.abs(self._fixation_q[self._gaze] - q[self._gaze]).max() < self._arrive_tolerance
        return bool(close and self.gate.max_speed(now - s.settle_s, now) <= s.update_speed_limit)

    def command(self, q: np.ndarray, area: AreaOfInterest | None) -> np.ndarray:
        """(n_head,) head joint velocities [rad/s] towards a fixation of ``area`` (none: the head stays)."""
        if area is None:
            return np.zeros(self._head.size)
        point, pose = np.asarray(area.point), q[self._platform]
        if self._stale(point, pose):
            self._fixation_q = self.ik.solve(q, point).q
            self._solved_for = (point.copy(), pose.copy())
        assert self._fixation_q is not None
        return self.head.command(q, self._fixation_q)

    def record(self, now: float, head: np.ndarray, yaw_rate: float) -> None:
        """The commanded gaze speed (head joints and the platform's turn) for the update gate."""
        self._velocity[self._head] = head
        self._gaze_speed[:-1] = self._velocity[self._gaze]
        self._gaze_speed[-1] = yaw_rate
        self.gate.record(now, self._gaze_speed)

    def _stale(self, point: np.ndarray, pose: np.ndarray) -> bool:
        if self._solved_for is None:
            return True
        s, (solved_point, solved_pose) = self.settings, self._solved_for
        return bool(distance(point, solved_point) > s.refixate_distance
                    or distance(pose[:2], solved_pose[:2]) > s.refixate_distance
                    or abs(pose[2] - solved_pose[2]) > self._refixate_yaw)
