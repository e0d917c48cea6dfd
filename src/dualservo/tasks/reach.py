"""Where the platform should stand so that both hands reach their grasps (paper III-C, made reach-aware).

The paper drives the platform to a pose fixed relative to the object. That
works while the object stands as it stood when the grasp was taught; turned by
25 degrees, a handle ends up beyond one arm's joint limits. Here the platform's
goal is chosen on the controller's own (nominal) model: candidate poses are
tried in order of preference, starting with the pose that shows the object to
the robot exactly as during teaching, and the first from which a damped
least-squares IK puts both hands on their pre- and grasp poses, every joint a
margin inside its limits, and the platform clear of the counter, is taken. When
no candidate passes, the task can say so at once instead of servoing into a
joint limit until it times out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualservo.control import kernel
from dualservo.geometry import planar_pose, pose_error, wrap_angle
from dualservo.model.nominal import NominalModel
from dualservo.perception.table import TableEstimate
from dualservo.robot.profile import SIDES, Side
from dualservo.tasks.settings import ReachSettings


@dataclass(frozen=True, slots=True)
class Reach:
    """How close one arm's IK came to a target."""

    position_error: float  # [m]
    rotation_error: float  # [rad]

    def within(self, tolerance: float, rotation_tolerance: float) -> bool:
        return self.position_error <= tolerance and self.rotation_error <= rotation_tolerance


class ArmReach:
    """Damped least-squares IK of one arm on the nominal model, every joint kept ``margin`` inside its limits.

    The rest of the robot stays at ``seed`` (its platform joints at zero: then the
    world frame is the platform frame, and targets are given in it).
    """

    def __init__(self, nominal: NominalModel, side: Side, margin_deg: float, iterations: int = 80,
                 damping: float = 0.05) -> None:
        profile = nominal.profile
        self.base = profile.base_frame
        self.tcp = profile.arms[side].tcp_frame
        self._tcp_id = nominal.frame_id(self.tcp)
        self.columns = profile.index(profile.arms[side].joints)
        self.platform = profile.index(profile.platform.joints)
        margin = math.radians(margin_deg)
        self.lower = nominal.lower[self.columns] + margin
        self.upper = nominal.upper[self.columns] - margin
        self.state = nominal.state()
        self.iterations = iterations
        self.damping2 = damping**2
        # the compiled steps loaded now, with a real step's argument types, not in the tick of the first plan
        kernel.pose_error(np.eye(4), np.eye(4))
        kernel.reach_step(self.state.frame_jacobian(self._tcp_id), self.columns, np.zeros(6), 0.05, 0.3,
                          self.damping2, self.state.q.copy(), self.lower, self.upper)

    def solve(self, T_platform_target: np.ndarray, seed: np.ndarray) -> Reach:
        """From the joint vector ``seed`` (its arm joints the IK's start; platform joints ignored)."""
        q = np.array(seed, dtype=float)
        q[self.platform] = 0.0
        self.state.update(q)
        target = self.state.T_world(self.base) @ T_platform_target
        error = np.zeros(6)
        for _ in range(self.iterations):
            self.state.update(q)
            error = kernel.pose_error(target, self.state.T_world(self.tcp))  # geometry.pose_error, compiled
            if error[:3] @ error[:3] < 1e-8 and error[3:] @ error[3:] < 1e-6:
                break
            # at most 5 cm and 0.3 rad a step; damped least squares, compiled (a plan takes a few hundred steps)
            kernel.reach_step(self.state.frame_jacobian(self._tcp_id), self.columns, error, 0.05, 0.3,
                              self.damping2, q, self.lower, self.upper)
        self.state.update(q)
        error = pose_error(self.state.T_world(self.tcp), target)
        return Reach(float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:])))


@dataclass(frozen=True, slots=True)
class PlatformPlan:
    """A platform goal and why: the hands' IK residuals from there, and how many poses were tried."""

    pose: np.ndarray | None  # (3,) x, y [m], yaw [rad] in W; None when no candidate lets both hands reach
    reaches: dict[Side, tuple[Reach, Reach]]  # (pre, grasp) per hand, at the chosen (or the best) candidate
    tried: int
    blocked_by_counter: int  # candidates too close to the counter's edge
    nearest: np.ndarray | None = None  # (3,) when pose is None: the candidate that came closest (None: all blocked)

    @property
    def worst(self) -> tuple[Side | None, float]:
        """The hand with the largest IK residual there, and that residual [m] (None, inf: nothing tried)."""
        if not self.reaches:
            return None, math.inf
        side = max(SIDES, key=lambda s: max(r.position_error for r in self.reaches[s]))
        return side, max(r.position_error for r in self.reaches[side])


class PlatformPlanner:
    """Chooses the platform's goal from the objects' estimates, the taught hand poses and the counter's edge."""

    def __init__(self, nominal: NominalModel, settings: ReachSettings) -> None:
        self.settings = settings
        self.platform = nominal.profile.platform
        self.arms = {side: ArmReach(nominal, side, settings.joint_margin_deg) for side in SIDES}

    def plan(self, targets: dict[Side, tuple[np.ndarray, np.ndarray]], approach: tuple[float, float],
             approach_yaw: float, object_yaw: float, table: TableEstimate | None, q: np.ndarray) -> PlatformPlan:
        """``targets``: (T_world_pre, T_world_grasp) per hand; ``approach``: the grasp centre in the platform
        frame as taught; ``approach_yaw``: the object's yaw in the platform frame as taught; ``q``: the joint
        readings (the arms' IK starts where they are)."""
        s = self.settings
        centre = np.mean([targets[side][1][:3, 3] for side in SIDES], axis=0)
        tried = blocked = 0
        best: PlatformPlan | None = None
        for offset in s.headings_deg:
            for distance in s.distances:
                heading = wrap_angle(object_yaw - approach_yaw + math.radians(offset))
                pose = _pose_for(centre, (approach[0] + distance, approach[1]), heading)
                if table is not None and \
                        table.in_front(pose, centre) < self._extent(table, pose, centre) + s.edge_clearance:
                    blocked += 1
                    continue
                tried += 1
                reaches = self._reaches(targets, pose, q)
                plan = PlatformPlan(pose, reaches, tried, blocked)
                if all(r.within(s.tolerance, math.radians(s.rotation_tolerance_deg))
                       for pair in reaches.values() for r in pair):
                    return plan
                if best is None or plan.worst[1] < best.worst[1]:
                    best = plan
        if best is not None and best.worst[1] <= s.give_up:
            return PlatformPlan(best.pose, best.reaches, tried, blocked)
        return PlatformPlan(None, best.reaches if best else {}, tried, blocked, best.pose if best else None)

    def _extent(self, table: TableEstimate, pose: np.ndarray, centre: np.ndarray) -> float:
        """[m] how far the footprint reaches towards the counter's edge from platform ``pose`` (x, y, yaw)."""
        x, y = -table.towards_front(centre)
        return self.platform.extent(wrap_angle(math.atan2(y, x) - pose[2]))

    def unreachable_from(self, pose: np.ndarray, targets: dict[Side, tuple[np.ndarray, np.ndarray]],
                         q: np.ndarray) -> tuple[Side, float] | None:
        """The hand that stays more than ``give_up`` short of its targets from platform ``pose`` (3,), and by how
        much [m]; None: both reach them."""
        plan = PlatformPlan(pose, self._reaches(targets, pose, q), 1, 0)
        return None if plan.worst[1] <= self.settings.give_up else plan.worst  # type: ignore[return-value]

    def _reaches(self, targets: dict[Side, tuple[np.ndarray, np.ndarray]], pose: np.ndarray, q: np.ndarray,
                 ) -> dict[Side, tuple[Reach, Reach]]:
        T_platform_world = np.linalg.inv(planar_pose(pose[0], pose[1], pose[2]))
        return {side: tuple(self.arms[side].solve(T_platform_world @ T, q) for T in targets[side])  # type: ignore[misc]
                for side in SIDES}


def _pose_for(centre: np.ndarray, approach: tuple[float, float], heading: float) -> np.ndarray:
    """(3,) platform pose whose frame holds ``centre`` at ``approach`` when it faces ``heading``."""
    c, s = math.cos(heading), math.sin(heading)
    ax, ay = approach
    return np.array([centre[0] - (c * ax - s * ay), centre[1] - (s * ax + c * ay), heading])


