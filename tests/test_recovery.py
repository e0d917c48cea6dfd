"""Reach-aware platform goals and stuck-hand detection (issue 10), each against an independent oracle."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from dualservo.errors import SettingsError
from dualservo.geometry import planar_pose, yaw
from dualservo.model import NominalModel
from dualservo.perception.table import TableEstimate
from dualservo.robot import load_profile
from dualservo.robot.profile import SIDES
from dualservo.settings import load_settings
from dualservo.tasks.poses import TASKS_DIR, TaughtTask
from dualservo.tasks.progress import ProgressMonitor
from dualservo.tasks.reach import ArmReach, PlatformPlanner
from dualservo.tasks.settings import ReachSettings, RecoverySettings

PROFILE = load_profile("armar3")
NOMINAL = NominalModel(PROFILE)
TAUGHT = TaughtTask.load(TASKS_DIR / "armar3" / "wok.toml")
EDGE = TableEstimate(math.pi / 2, np.array([0.40, 0.0, 0.90]))  # the counter's front edge, along y at x = 0.40


def test_arm_ik_reaches_a_pose_the_arm_can_take_and_stops_short_of_one_it_cannot() -> None:
    """Oracle: the forward kinematics of a configuration inside the limits; and a target 1.5 m away."""
    rng = np.random.default_rng(7)
    arm = ArmReach(NOMINAL, "left", margin_deg=0.0, iterations=200)
    columns = arm.columns
    seed = PROFILE.posture("tucked")
    for _ in range(5):
        q = seed.copy()
        lower, upper = NOMINAL.lower[columns], NOMINAL.upper[columns]
        q[columns] = lower + (upper - lower) * rng.uniform(0.3, 0.7, columns.size)
        state = NOMINAL.state(q)
        T_platform_tcp = state.T(PROFILE.base_frame, arm.tcp)
        reach = arm.solve(T_platform_tcp, seed)
        assert reach.position_error < 1e-3 and reach.rotation_error < math.radians(0.5), reach
    far = planar_pose(1.5, 0.0, 0.0, 1.0)
    assert arm.solve(far, seed).position_error > 0.5


def _wok(x: float, y: float, yaw_deg: float) -> dict:
    T = planar_pose(x, y, math.radians(yaw_deg), 0.90)
    return T, {side: TAUGHT.targets(side, T) for side in SIDES}


@pytest.mark.parametrize("yaw_deg", [0.0, 25.0, -30.0])
def test_the_platform_goal_shows_the_wok_as_it_was_taught_when_the_counter_allows(yaw_deg: float) -> None:
    """Oracle: the taught geometry itself (grasp centre at taught.approach in the platform frame, wok turned as
    when taught); and the counter: the footprint stays in front of its edge."""
    planner = PlatformPlanner(NOMINAL, ReachSettings())
    T_wok, targets = _wok(0.58, 0.2, yaw_deg)
    plan = planner.plan(targets, TAUGHT.approach, 0.0, math.radians(yaw_deg), EDGE, PROFILE.posture("tucked"))
    assert plan.pose is not None, plan
    T_platform = planar_pose(*plan.pose)
    assert abs(math.degrees(yaw(np.linalg.solve(T_platform, T_wok)))) < 1e-6  # the wok turned as taught
    centre = np.mean([targets[side][1][:3, 3] for side in SIDES], axis=0)
    centre_P = np.linalg.solve(T_platform, np.r_[centre, 1.0])[:3]
    assert abs(centre_P[1] - TAUGHT.approach[1]) < 1e-9
    assert TAUGHT.approach[0] - 1e-9 <= centre_P[0] <= TAUGHT.approach[0] + 0.06  # taught, or a little back
    assert plan.pose[0] + PROFILE.platform.radius + ReachSettings().edge_clearance <= 0.40 + 1e-9


def test_a_wok_too_deep_on_the_counter_is_reported_unreachable() -> None:
    planner = PlatformPlanner(NOMINAL, ReachSettings())
    _, targets = _wok(0.90, 0.0, 0.0)
    plan = planner.plan(targets, TAUGHT.approach, 0.0, 0.0, EDGE, PROFILE.posture("tucked"))
    assert plan.pose is None and plan.tried == 0 and plan.blocked_by_counter > 0


def test_edge_distance_is_signed_by_the_side_of_the_counter() -> None:
    on_counter = np.array([0.7, 0.0, 0.9])
    assert EDGE.in_front(np.array([0.1, 0.3, 0.0]), on_counter) == pytest.approx(0.30)
    assert EDGE.in_front(np.array([0.5, 0.3, 0.0]), on_counter) == pytest.approx(-0.10)
    np.testing.assert_allclose(EDGE.towards_front(on_counter), [-1.0, 0.0], atol=1e-12)
    flipped = TableEstimate(-math.pi / 2, EDGE.point)  # the same edge, the other way along it
    assert flipped.in_front(np.array([0.1, 0.3, 0.0]), on_counter) == pytest.approx(0.30)
    np.testing.assert_allclose(flipped.towards_front(on_counter), [-1.0, 0.0], atol=1e-12)


def _watch(monitor: ProgressMonitor, errors: list[float], force: np.ndarray | None = None, dt: float = 0.01,
           age: float = 0.0, free: bool = False) -> tuple[float, str] | None:
    """Feed a hand moving along +x towards a target at x = 0; returns (time, reason) of the first stuck."""
    target = np.zeros(3)
    force = np.zeros(3) if force is None else force
    for k, error in enumerate(errors):
        stuck = monitor.update(k * dt, error, target, np.array([-error, 0.0, 0.0]), force, age, free)
        if stuck is not None:
            return k * dt, stuck.reason
    return None


def test_a_hand_that_keeps_closing_in_is_never_stuck() -> None:
    assert _watch(ProgressMonitor(RecoverySettings()), list(np.linspace(0.3, 0.003, 2000))) is None


def test_a_hand_that_stops_short_is_stuck_after_the_stall_time() -> None:
    s = RecoverySettings()
    errors = list(np.linspace(0.05, 0.01, 9)) + [0.01] * 1000  # 5 mm closer each tick, then no closer
    time, reason = _watch(ProgressMonitor(s), errors)
    last_progress = 8 * 0.01  # the last tick that brought it closer
    assert last_progress + s.stall_s < time <= last_progress + s.stall_s + 0.011
    assert "no progress" in reason and "10 mm short" in reason


def test_a_push_against_the_way_makes_a_hand_stuck_and_a_push_across_it_does_not() -> None:
    s = RecoverySettings()
    errors = list(np.linspace(0.05, 0.02, 300))  # still progressing
    against = np.array([-(s.contact_force + 1.0), 0.0, 0.0])  # the hand moves along +x
    time, reason = _watch(ProgressMonitor(s), errors, force=against)
    assert s.contact_s <= time <= s.contact_s + 0.011 and "pushed back" in reason
    across = np.array([0.0, 0.0, 3 * s.contact_force])
    assert _watch(ProgressMonitor(s), errors, force=across) is None


def test_on_its_way_to_a_pre_pose_any_touch_makes_a_hand_stuck_after_the_shorter_time() -> None:
    """In free space (a pre-pose) a touch from any side is an obstacle: stuck after free_contact_s; the same touch
    on the way to a grasp, across the way, is the handle under the fingers and never makes it stuck."""
    s = RecoverySettings()
    errors = list(np.linspace(0.05, 0.02, 300))  # still progressing
    across = np.array([0.0, 0.0, s.contact_force + 1.0])  # a finger on top of an edge pushes the hand up
    time, reason = _watch(ProgressMonitor(s), errors, force=across, free=True)
    assert s.free_contact_s <= time <= s.free_contact_s + 0.011 and "on its way to the pre-pose" in reason
    assert _watch(ProgressMonitor(s), errors, force=across) is None
    light = np.array([0.0, 0.0, s.contact_force - 0.5])
    assert _watch(ProgressMonitor(s), errors, force=light, free=True) is None


def test_touching_while_the_object_goes_unseen_makes_a_hand_stuck_at_once() -> None:
    s = RecoverySettings()
    against = np.array([-(s.contact_force + 1.0), 0.0, 0.0])
    time, reason = _watch(ProgressMonitor(s), [0.02] * 10, force=against, age=s.stale_object_s + 0.1)
    assert time == 0.0 and "unseen" in reason


def test_scenario_defaults_then_the_file_then_the_command_line(tmp_path: Path) -> None:
    from dualservo.experiments.scenarios import SCENARIOS

    path = tmp_path / "settings.toml"
    path.write_text("seed = 5\n[scene.objects.wok]\nposition = [0.60, 0.40]\n")
    settings = load_settings(path, {"seed": 11}, defaults=SCENARIOS["wok"].scene())
    wok = settings.scene.objects["wok"]
    assert wok.position == (0.60, 0.40)  # the file over the scenario
    assert wok.yaw_jitter_deg == 8.0 and "cup" in settings.scene.objects  # the scenario where the file is silent
    assert settings.seed == 11  # the command line over the file


def test_an_object_off_the_counter_is_an_error_that_says_so(tmp_path: Path) -> None:
    path = tmp_path / "settings.toml"
    path.write_text("[scene.objects.wok]\nposition = [5.0, 0.0]\n")
    with pytest.raises(SettingsError, match="not on the counter"):
        load_settings(path)


class FakeWorld:
    """What a grasp's controller would see, scripted: a wok standing still and hands that go where told, except
    that they stop ``stop_short`` before a grasp pose (something in the way)."""

    def __init__(self, stop_short: float) -> None:
        self.T_wok = planar_pose(0.58, 0.0, 0.0, 0.90)
        self.hands = {side: TAUGHT.targets(side, self.T_wok)[0].copy() for side in SIDES}  # at the pre-poses
        for T in self.hands.values():
            T[0, 3] -= 0.05
        self.stop_short = stop_short
        self.q = PROFILE.posture("tucked")

    def context(self, time: float, seen: bool):
        from dualservo.estimation import Estimate, HandEstimate, ObjectEstimate
        from dualservo.tasks.base import TickContext

        hands = {side: HandEstimate(T, T, np.zeros(3), time, 0.0, 0.002, False) for side, T in self.hands.items()}
        last = time if seen else self.last_seen
        self.last_seen = last
        wok = ObjectEstimate("wok", self.T_wok, np.zeros(3), 0.0, last, time - last, 0.002)
        return TickContext(time, self.q, Estimate(time, hands, {"wok": wok}), {s: np.zeros(3) for s in SIDES}, True)

    def move(self, output) -> None:
        """Each hand to its target, but a grasp target only to within stop_short, from behind."""
        for side, target in output.arm_targets.items():
            if target is None:
                continue
            T = np.array(target)
            if output.stages.get(side) == "grasp" and output.phase in ("approach", "grasp"):
                T[0, 3] -= self.stop_short
            self.hands[side] = T


def test_a_grasp_that_cannot_finish_backs_off_looks_again_and_stops_after_its_attempts() -> None:
    """Oracle: the recovery settings themselves (stall time, attempts) and the scripted world."""
    from dualservo.gaze import AttentionPlanner, FixationIK
    from dualservo.gaze.settings import GazeSettings
    from dualservo.perception import HeadEyeModel
    from dualservo.tasks.bimanual import BimanualGrasp
    from dualservo.tasks.settings import GraspSettings

    settings = GraspSettings()
    attention = AttentionPlanner(FixationIK(NOMINAL, HeadEyeModel(NOMINAL)), GazeSettings())
    grasp = BimanualGrasp(TAUGHT, settings, attention)
    world = FakeWorld(stop_short=0.01)  # 10 mm short of each grasp pose, for ever
    world.last_seen = 0.0
    phases, failure, dt = [], None, 0.01
    modes: dict[str, set[str]] = {}
    for k in range(int(120 / dt)):
        t = k * dt
        output = grasp.step(world.context(t, seen=grasp.phase in ("init", "relook")))
        phases.append((t, output.phase))
        modes.setdefault(output.phase, set()).add(output.force_mode)
        if output.failure is not None:
            failure = output.failure
            break
        world.move(output)
    assert failure is not None, "the grasp neither finished nor gave up"
    # backing off, the hands give way to a lighter touch (a hand caught under a handle drops free of it)
    assert modes["retreat"] == modes["relook"] == {"release"} and modes["grasp"] == {"safety"}
    attempts = settings.recovery.attempts
    assert failure.startswith(f"grasp given up after {attempts} attempts")
    assert all(f"attempt {n}: " in failure and "no progress" in failure for n in range(1, attempts + 1))
    retreats = [t for (t, p), (_, before) in zip(phases[1:], phases[:-1], strict=True) if p == "retreat" != before]
    assert len(retreats) == attempts - 1  # backed off between attempts, not after the last
    first_grasp = next(t for t, p in phases if p == "grasp")
    assert first_grasp + settings.recovery.stall_s < retreats[0] < first_grasp + settings.recovery.stall_s + 0.5
    assert all(p != "close" for _, p in phases)  # never closed short of the grasp


def test_settle_closes_when_settled_or_after_the_wait() -> None:
    from dualservo.tasks.progress import Settle

    settle = Settle(settled=0.001, settle_s=0.5)
    assert not settle(0.0, False, 0.0005)  # not at the grasp: never
    assert not settle(1.0, True, 0.002)  # at the grasp, not settled: wait
    assert not settle(1.4, True, 0.002)
    assert settle(1.5, True, 0.002)  # waited settle_s
    assert not settle(1.6, False, 0.002)  # left the grasp: the wait starts over
    assert not settle(1.7, True, 0.002)
    assert settle(1.8, True, 0.0009)  # settled: at once


def _grasp(**kwargs):
    from dualservo.gaze import AttentionPlanner, FixationIK
    from dualservo.gaze.settings import GazeSettings
    from dualservo.perception import HeadEyeModel
    from dualservo.tasks.bimanual import BimanualGrasp
    from dualservo.tasks.settings import GraspSettings

    attention = AttentionPlanner(FixationIK(NOMINAL, HeadEyeModel(NOMINAL)), GazeSettings())
    return BimanualGrasp(TAUGHT, GraspSettings(), attention, **kwargs)


def _reach_from_centre(world: FakeWorld) -> float:
    """[m] the nearer hand's horizontal distance from the wok's origin."""
    return min(float(np.linalg.norm(T[:2, 3] - world.T_wok[:2, 3])) for T in world.hands.values())


def _run(grasp, world: FakeWorld, seen, until: float = 60.0):
    """Step the grasp in the scripted world; ``seen(t, phase)`` says whether the wok shows in this frame."""
    world.last_seen = 0.0
    phases, outputs = [], []
    for k in range(int(until / 0.01)):
        t = k * 0.01
        output = grasp.step(world.context(t, seen=seen(t, grasp.phase)))
        phases.append(output.phase)
        outputs.append(output)
        if output.failure is not None or output.phase == "retreat" and phases.count("retreat") > 1 and \
                phases[-2] != "retreat":
            break
        world.move(output)
    return phases, outputs


def _first(phases: list[str], phase: str, after: int = 0) -> int:
    """The first tick at or after ``after`` in ``phase`` (a hand already near its pre-pose starts in "grasp")."""
    wanted = ("approach", "grasp") if phase == "attempt" else (phase,)
    return next(k for k in range(after, len(phases)) if phases[k] in wanted)


def test_a_hand_that_hides_the_object_after_backing_off_withdraws_sideways_and_the_grasp_goes_on() -> None:
    """Oracle: the scripted world hides the wok until the nearer hand is 40 mm farther from it than where the
    relook began; the recovery settings give how far the hands withdraw (horizontally, away from the wok)."""
    grasp = _grasp()
    world = FakeWorld(stop_short=0.01)
    withdraw = grasp.settings.recovery.withdraw
    start: list[float] = []

    def seen(t: float, phase: str) -> bool:
        if phase == "init":
            return True
        if phase != "relook":
            return False
        if not start:
            start.append(_reach_from_centre(world))
        return _reach_from_centre(world) > start[0] + 0.04

    phases, outputs = _run(grasp, world, seen)
    relook = _first(phases, "relook")
    again = _first(phases, "attempt", relook)  # the next attempt began: the wok was found again
    before, after = outputs[relook].arm_targets, outputs[again - 1].arm_targets
    centre = world.T_wok[:2, 3]
    for side in SIDES:
        moved = after[side][:3, 3] - before[side][:3, 3]
        assert abs(moved[2]) < 1e-9 and abs(float(np.linalg.norm(moved)) - withdraw) < 1e-9
        outward = before[side][:2, 3] - centre
        assert moved[:2] @ outward / np.linalg.norm(outward) > 0.9 * withdraw  # away from the wok
        np.testing.assert_allclose(after[side][:3, :3], before[side][:3, :3], atol=1e-12)  # same orientation


class FakeReach:
    """A planner that finds the grasp out of reach until the platform has driven again."""

    def __init__(self) -> None:
        self.driven = False

    def unreachable_from(self, pose, targets, q):
        return None if self.driven else ("left", 0.045)


class FakeDrive:
    """A platform approach that arrives after ``ticks`` steps, or fails."""

    def __init__(self, reach: FakeReach, ticks: int = 50, failure: str | None = None) -> None:
        self.reach, self.ticks, self.failure, self.restarts, self.steps = reach, ticks, failure, 0, 0

    def restart(self) -> None:
        self.restarts += 1
        self.steps = 0

    def step(self, context):
        from dualservo.tasks.base import TaskOutput

        self.steps += 1
        if self.failure is not None:
            return TaskOutput("drive", failure=self.failure)
        done = self.steps >= self.ticks
        self.reach.driven = self.reach.driven or done
        return TaskOutput("drive", platform_target=np.array([0.1, 0.0, 0.0]), done=done)


def test_an_object_found_out_of_reach_after_backing_off_makes_the_platform_drive_again() -> None:
    """Oracle: the scripted planner (out of reach until driven) and drive (arrives after 50 ticks): the phases
    must go relook, reposition, relook, approach, with the hands held where they were and the platform driven."""
    reach = FakeReach()
    drive = FakeDrive(reach)
    grasp = _grasp(reach=reach, profile=PROFILE, platform=drive)
    world = FakeWorld(stop_short=0.01)
    phases, outputs = _run(grasp, world, lambda t, phase: phase in ("init", "relook"))
    reposition = _first(phases, "reposition")
    relook_again = _first(phases, "relook", reposition)
    _first(phases, "attempt", relook_again)
    assert drive.restarts == 1 and drive.steps == 50
    held = outputs[reposition].arm_targets
    for k in range(reposition, relook_again):
        assert outputs[k].platform_target is not None
        for side in SIDES:
            np.testing.assert_array_equal(outputs[k].arm_targets[side], held[side])


@pytest.mark.parametrize("failure", [None, "no platform pose lets both hands reach"])
def test_out_of_reach_again_or_nowhere_to_stand_is_a_safe_stop_that_says_why(failure: str | None) -> None:
    """Still out of reach after driving again (a planner that never agrees), or a drive that finds no pose."""
    reach = FakeReach()
    drive = FakeDrive(reach, failure=failure)
    reach.unreachable_from = lambda pose, targets, q: ("left", 0.045)  # type: ignore[method-assign]
    grasp = _grasp(reach=reach, profile=PROFILE, platform=drive)
    world = FakeWorld(stop_short=0.01)
    phases, outputs = _run(grasp, world, lambda t, phase: phase in ("init", "relook"))
    message = outputs[-1].failure
    assert message is not None and drive.restarts == 1
    if failure is None:
        assert "out of reach from where the platform stands" in message and "45 mm short" in message
    else:
        assert "could not stand anywhere better" in message and failure in message


def test_the_counter_edge_seen_again_where_it_was_keeps_the_platform_goal() -> None:
    """Oracle: the edge's geometry (along y at x = 0.40): a sighting 5 mm off the line and 0.5 deg turned is the
    same edge with a 10 mm tolerance, 20 mm off or 3 deg turned is not; with no tolerance only the same estimate."""
    from dualservo.gaze import GazeSearch, SearchArea
    from dualservo.tasks.approach import PlatformApproach
    from dualservo.tasks.settings import ApproachSettings

    def approach(distance: float) -> PlatformApproach:
        a = PlatformApproach(NOMINAL, TAUGHT, ApproachSettings(replan_edge_distance=distance),
                             GazeSearch(SearchArea()))
        a._planned_table = EDGE
        return a

    near = TableEstimate(EDGE.yaw + math.radians(0.5), EDGE.point + np.array([0.005, 0.30, 0.0]))
    off = TableEstimate(EDGE.yaw, EDGE.point + np.array([0.02, 0.0, 0.0]))
    turned = TableEstimate(EDGE.yaw + math.radians(3.0), EDGE.point)
    tolerant, strict = approach(0.01), approach(0.0)
    assert tolerant._same_edge(EDGE) and tolerant._same_edge(near)
    assert not tolerant._same_edge(off) and not tolerant._same_edge(turned) and not tolerant._same_edge(None)
    assert strict._same_edge(EDGE) and not strict._same_edge(near)
    with pytest.raises(ValueError, match="replan_edge_distance"):
        ApproachSettings(replan_edge_distance=-0.01)


class NoPose:
    """A planner that finds no platform pose; the closest candidate half a metre in front of the wok."""

    def __init__(self) -> None:
        self.calls: list[float] = []

    def plan(self, targets, approach, approach_yaw, object_yaw, table, q):
        from dualservo.tasks.reach import PlatformPlan, Reach

        self.calls.append(float(q[PROFILE.index(PROFILE.platform.joints)][0]))
        short = {side: (Reach(0.0, 0.0), Reach(0.045, 0.0)) for side in SIDES}
        return PlatformPlan(None, short, 20, 0, np.array([0.08, 0.0, 0.0]))


def test_no_platform_pose_from_afar_drives_closer_and_plans_again_before_it_gives_up() -> None:
    """Oracle: the scripted planner (never a pose) and the confirm distance: from 1.5 m the platform is sent to the
    closest candidate, without a failure; arrived there (0.5 m from the wok) the plan is made again and fails."""
    from dualservo.estimation import Estimate, HandEstimate, ObjectEstimate
    from dualservo.gaze import GazeSearch, SearchArea
    from dualservo.tasks.approach import PlatformApproach
    from dualservo.tasks.base import TickContext
    from dualservo.tasks.settings import ApproachSettings

    approach = PlatformApproach(NOMINAL, TAUGHT, ApproachSettings(), GazeSearch(SearchArea()))
    approach.planner = NoPose()  # type: ignore[assignment]
    T_wok = planar_pose(0.58, 0.0, 0.0, 0.90)
    hands = {side: HandEstimate(np.eye(4), np.eye(4), np.zeros(3), None, 0.0, 0.01, False) for side in SIDES}
    platform = PROFILE.index(PROFILE.platform.joints)

    def context(x: float, time: float) -> TickContext:
        q = PROFILE.posture("tucked")
        q[platform] = (x, 0.0, 0.0)
        wok = ObjectEstimate("wok", T_wok, np.zeros(3), 0.0, time, 0.0, 0.002)
        return TickContext(time, q, Estimate(time, hands, {"wok": wok}), {s: np.zeros(3) for s in SIDES}, True)

    far = approach.step(context(-0.92, 0.0))  # 1.5 m from the wok
    assert far.failure is None and approach.provisional
    np.testing.assert_allclose(far.platform_target, [0.08, 0.0, 0.0], atol=1e-9)
    near = approach.step(context(0.08, 0.1))  # arrived at the closest candidate
    assert near.failure is not None and "planned again from close by" in near.failure and "45 mm short" in near.failure
    assert approach.planner.calls == [-0.92, 0.08]  # type: ignore[attr-defined]


def _in_counter(p: np.ndarray, below: float = 0.045) -> bool:
    """The hand at TCP ``p`` has part of it inside the counter as the simulator builds it: a top 4 cm thick whose
    front edge is at x = 0.40 and top at 0.90, on a cabinet set 6 cm back. The hand is the segment from its TCP
    down to its thumb, ``below`` under it."""
    x, high, low = p[0], p[2], p[2] - below
    top, bottom = EDGE.point[2], EDGE.point[2] - 0.04
    in_top = x > EDGE.point[0] and low < top and high > bottom
    return bool(in_top or (x > EDGE.point[0] + 0.06 and low < bottom))


@pytest.mark.parametrize("clear_height", [0.10, 0.0])
def test_a_hand_that_starts_low_in_front_of_the_counter_or_beneath_it_rises_clear_first(clear_height: float) -> None:
    """Oracle: the counter's box (front edge at x = 0.40, top at 0.90, the EDGE the task sees) and hands that
    move in straight lines at 0.1 m/s towards their targets. One hand starts below the top, 8 cm in front of
    the edge (the fault suite's start near a singularity); the other beneath the top, 3 cm behind its edge. With
    clearing their paths to the pre-poses never enter the counter; without it (clear_height 0) they do: the
    check can fail."""
    import dataclasses

    from dualservo.estimation import Estimate, HandEstimate, ObjectEstimate
    from dualservo.gaze import AttentionPlanner, FixationIK
    from dualservo.gaze.settings import GazeSettings
    from dualservo.perception import HeadEyeModel
    from dualservo.tasks.base import TickContext
    from dualservo.tasks.bimanual import BimanualGrasp
    from dualservo.tasks.settings import GraspSettings

    settings = dataclasses.replace(GraspSettings(), clear_height=clear_height)
    grasp = BimanualGrasp(TAUGHT, settings, AttentionPlanner(FixationIK(NOMINAL, HeadEyeModel(NOMINAL)),
                                                             GazeSettings()))
    T_wok = planar_pose(0.58, 0.0, 0.0, 0.90)
    start = {"left": (0.32, 0.35, 0.89), "right": (0.43, -0.30, 0.80)}
    hands = {}
    for side, p in start.items():
        hands[side] = TAUGHT.targets(side, T_wok)[0].copy()
        hands[side][:3, 3] = p
    entered = {side: False for side in SIDES}
    stages = set()
    dt = 0.01
    for k in range(int(20 / dt)):
        t = k * dt
        estimates = {side: HandEstimate(T, T, np.zeros(3), t, 0.0, 0.002, False) for side, T in hands.items()}
        wok = ObjectEstimate("wok", T_wok, np.zeros(3), 0.0, t, 0.0, 0.002)
        output = grasp.step(TickContext(t, PROFILE.posture("tucked"), Estimate(t, estimates, {"wok": wok}),
                                        {s: np.zeros(3) for s in SIDES}, True, EDGE))
        if output.phase == "grasp" or output.failure is not None:
            break
        for side, target in output.arm_targets.items():
            if target is None:
                continue
            stages.add(output.stages[side])
            step = target[:3, 3] - hands[side][:3, 3]
            hands[side] = np.array(target)
            hands[side][:3, 3] = target[:3, 3] - step + step * min(1.0, 0.1 * dt / max(np.linalg.norm(step), 1e-9))
            entered[side] |= _in_counter(hands[side][:3, 3])
    assert output.phase == "grasp", output.failure  # both at their pre-poses, on to the grasps
    if clear_height:
        assert "clear" in stages and not any(entered.values())
    else:
        assert "clear" not in stages and all(entered.values())
