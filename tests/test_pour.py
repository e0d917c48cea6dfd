"""The pour (experiment V-B): juice that flows and is counted, the decoupled motion's poses, carried objects."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualservo.config import build, dumps, load_toml
from dualservo.control import ArmsControl, ArmServo, FramePoseFeature, HeldObjectFeature
from dualservo.errors import SettingsError
from dualservo.experiments.pour import ABOVE, AXIS_DEG, BACK, READY_DEG, pour_poses
from dualservo.model import NominalModel
from dualservo.objects import CartonModel
from dualservo.robot import Command, RobotProfile
from dualservo.robot.profile import SIDES, Side
from dualservo.settings import load_settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.objects import juice_grid
from dualservo.sim.operator import SimOperator
from dualservo.tasks.base import TaskOutput
from dualservo.tasks.decoupled import DecoupledPour
from dualservo.tasks.motion import Motion, shared_point
from dualservo.tasks.poses import TaughtTask, load_task
from dualservo.tasks.settings import PourSettings


def _juice_scene(**overrides: object) -> SimBackend:
    scene = {"sim.gap.preset": "off", "scene.robot.posture": "tucked",
             "scene.objects": {"cup": {"position": [0.80, 0.40]}, "carton": {"position": [0.80, 0.20]}},
             "scene.juice": {"particles": 40}, **overrides}
    return SimBackend(load_settings(overrides=scene))


def test_juice_fills_the_carton_and_stays_in_it_at_rest() -> None:
    backend = _juice_scene()
    truth = SimTruth(backend)
    for _ in range(30):
        backend.send(Command.zero(backend.profile))
        backend.step()
    count = truth.juice()
    assert count is not None and truth.juice_particles == 40
    assert count.in_carton == 40 and count.poured == 0
    # the oracle: every particle centre inside the carton's walls, read straight from MuJoCo
    T = truth.T_kitchen_object("carton")
    carton = backend.settings.objects.carton
    for k in range(40):
        p = np.linalg.solve(T, np.r_[truth.T_kitchen_body(f"juice{k}")[:3, 3], 1.0])[:3]
        assert np.all(np.abs(p[:2]) < carton.width / 2 - carton.wall) and 0 < p[2] < carton.body_height
    backend.close()


def test_a_carton_turned_over_a_cup_pours_into_it_and_every_particle_is_counted_once() -> None:
    backend = _juice_scene()
    truth, operator = SimTruth(backend), SimOperator(backend)
    for _ in range(10):
        backend.send(Command.zero(backend.profile))
        backend.step()
    cup = truth.T_kitchen_object("cup")
    carton = backend.settings.objects.carton
    # The operator carries the carton (placed anew every tick, so its juice comes along through contacts): up
    # and over the cup, then turned upside down about the middle of its lid in 1.5 s, 1.5 cm over the cup's rim.
    start = truth.T_kitchen_object("carton")
    lid = np.array([0.0, 0.0, carton.body_height])
    rim = cup[:3, 3] + [0.0, 0.0, backend.settings.objects.cup.height]
    over = np.eye(4)
    over[:3, 3] = rim + [0.0, 0.0, 0.05]  # upright, its base 5 cm over the rim
    turned = np.eye(4)
    turned[:3, :3] = Rotation.from_euler("x", 180, degrees=True).as_matrix()
    turned[:3, 3] = rim + [0.0, 0.0, 0.015 + carton.body_height]  # upside down, its lid 1.5 cm over the rim
    path = [Motion(start, over, 60, np.zeros(3)), Motion(over, turned, 150, lid), Motion(turned, turned, 1, lid)]
    counts = []
    for motion, ticks in zip(path, (60, 150, 80), strict=True):
        for k in range(ticks):
            operator.place_object("carton", motion.at(k + 1))
            backend.send(Command.zero(backend.profile))
            backend.step()
            count = truth.juice()
            assert count is not None
            counts.append(count)
            assert count.in_carton + count.in_cup + count.spilled + count.in_flight == 40
    print(f"\ncarried: {counts[59]}; turned: {counts[209]}; 0.8 s later: {counts[-1]}")
    assert counts[59].in_carton == 40  # carried upright, nothing lost
    assert counts[-1].in_cup >= 30  # the lid's gaps are over the cup's opening
    assert counts[-1].in_carton <= 5
    backend.close()


def test_juice_needs_a_carton_and_must_fit_in_it() -> None:
    with pytest.raises(SettingsError, match="scene.juice: needs a carton"):
        load_settings(overrides={"scene.objects": {"cup": {"position": [0.8, 0.2]}}, "scene.juice": {}})
    with pytest.raises(SettingsError, match="do not fit in the carton"):
        _juice_scene(**{"scene.juice": {"particles": 2000}})
    with pytest.raises(ValueError, match="juice particles larger"):
        juice_grid(CartonModel(), 10, 0.04)


def test_the_pouring_pose_puts_the_carton_s_lowest_lid_corner_over_the_cup_and_turns_about_it() -> None:
    """Independent oracle: the carton's corners, turned by the poses, against the cup's axis and rim."""
    cup_height, width, body = 0.10, 0.07, 0.165
    poses = pour_poses(cup_height, width, body)
    T_cup = poses["cup_pour"]
    corners = np.array([[sx * width / 2, sy * width / 2, z] for sx in (-1, 1) for sy in (-1, 1)
                        for z in (0.0, body)])
    rim = T_cup[:3, 3] + [0.0, 0.0, cup_height]
    T_pour, T_ready = T_cup @ poses["carton_pour"], T_cup @ poses["carton_ready"]
    world = corners @ T_pour[:3, :3].T + T_pour[:3, 3]
    k = np.argmin(world[:, 2])
    low = world[k]
    # the spout: BACK from the cup's axis, against the way the carton tips (the juice shoots that way)
    axis = np.array([np.cos(np.radians(AXIS_DEG)), np.sin(np.radians(AXIS_DEG)), 0.0])
    tips = T_pour[:3, 2] - T_pour[:3, 2] @ axis * axis  # the carton's top, projected off the tilt axis
    assert np.linalg.norm(low[:2] - rim[:2]) == pytest.approx(BACK, abs=1e-9)
    assert np.dot(low[:2] - rim[:2], tips[:2]) < 0
    assert low[2] == pytest.approx(rim[2] + ABOVE, abs=1e-9)
    tilt = np.degrees(np.arccos(T_pour[2, 2]))
    assert 95 < tilt < 130  # the carton's bottom above its lid: it pours
    # ready: the same corner in the same place, tipped less than level (nothing runs out yet)
    ready = corners[k] @ T_ready[:3, :3].T + T_ready[:3, 3]
    assert np.allclose(ready, low, atol=1e-9)
    assert np.degrees(np.arccos(T_ready[2, 2])) == pytest.approx(READY_DEG, abs=1e-6) and READY_DEG < 90
    # the task's turn from ready to pour keeps that point where it is
    spout = shared_point(poses["carton_ready"], poses["carton_pour"])
    turn = Motion(T_ready, T_pour, 3.0, spout)
    for t in (0.5, 1.5, 2.5):
        T = turn.at(t)
        assert np.allclose(T[:3, :3] @ corners[k] + T[:3, 3], low, atol=1e-9)
    beside = T_cup @ poses["carton_beside"]
    assert beside[2, 2] == pytest.approx(1.0)  # upright before it tilts
    assert beside[2, 3] > rim[2]  # and wholly above the cup


def test_the_shared_point_of_two_poses_is_the_one_they_put_in_the_same_place() -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        A = np.eye(4)
        A[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        A[:3, 3] = rng.normal(size=3)
        point = rng.normal(size=3)
        turn = np.eye(4)  # B = a turn about the world point A @ point
        turn[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        centre = A[:3, :3] @ point + A[:3, 3]
        turn[:3, 3] = centre - turn[:3, :3] @ centre
        B = turn @ A
        found = shared_point(A, B)
        assert np.allclose(A[:3, :3] @ found + A[:3, 3], B[:3, :3] @ found + B[:3, 3], atol=1e-9)
        # on the turn's axis through the point (any such point stays put)
        axis = A[:3, :3].T @ Rotation.from_matrix(turn[:3, :3]).as_rotvec()
        off = found - point
        assert np.linalg.norm(off - off @ axis / (axis @ axis) * axis) < 1e-9


def test_a_motion_ends_where_it_should_and_its_pivot_goes_straight() -> None:
    start = np.eye(4)
    end = np.eye(4)
    end[:3, :3] = Rotation.from_rotvec([0.0, 1.2, 0.4]).as_matrix()
    end[:3, 3] = [0.1, -0.2, 0.3]
    pivot = np.array([0.0, 0.0, 0.165])
    motion = Motion(start, end, 2.0, pivot)
    assert np.allclose(motion.at(0.0), start) and np.allclose(motion.at(2.0), end)
    assert np.allclose(motion.at(5.0), end)
    for fraction in np.linspace(0.99999, 1.0, 2001):  # where the profile's rounding passes 1 (it once broke a pour)
        t = 2.0 * float(fraction)
        assert np.all(np.isfinite(motion.at(t))) and np.all(np.isfinite(motion.twist(t)))
    p0, p1 = start[:3, 3] + pivot, end[:3, :3] @ pivot + end[:3, 3]
    for t in (0.3, 0.7, 1.0, 1.6):
        T = motion.at(t)
        p = T[:3, :3] @ pivot + T[:3, 3]
        # on the segment from p0 to p1
        along = np.dot(p - p0, p1 - p0) / np.dot(p1 - p0, p1 - p0)
        assert np.linalg.norm(p - (p0 + along * (p1 - p0))) < 1e-9 and 0 <= along <= 1
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)


def test_an_arm_carrying_an_object_servos_the_object_s_frame(profile: RobotProfile, nominal: NominalModel) -> None:
    """ArmsControl with a held object gives the step of the servo on HeldObjectFeature (eq. 6-7), and none at the
    target."""
    settings = load_settings().controller.control
    arms = ArmsControl(nominal, settings)
    side = "left"
    state = nominal.state(profile.posture("ready"))
    T_tcp = state.T_world(profile.arms[side].tcp_frame)
    T_tcp_object = np.eye(4)
    T_tcp_object[:3, 3] = [0.15, 0.0, 0.013]
    target = T_tcp @ T_tcp_object
    target[:3, 3] += [0.02, -0.01, 0.03]
    hands = {s: state.T_world(profile.arms[s].tcp_frame) for s in ("left", "right")}
    forces = {s: np.zeros(3) for s in ("left", "right")}
    steps = arms.step(state, {side: target, "right": None}, hands, forces, "off", {}, held={side: T_tcp_object})
    servo = ArmServo(nominal, side, settings.arm)
    hand = FramePoseFeature(nominal, profile.arms[side].tcp_frame, servo.columns)
    expected = servo.step(state, target, T_tcp @ T_tcp_object, feature=HeldObjectFeature(hand, T_tcp_object))
    step = steps[side]
    assert step is not None
    assert np.allclose(step.qd, expected.qd, atol=1e-12)
    assert np.allclose(step.error[:3], [0.02, -0.01, 0.03], atol=1e-12)  # the object's error, not the hand's
    at_target = arms.step(state, {side: T_tcp @ T_tcp_object, "right": None}, hands, forces, "off", {},
                          held={side: T_tcp_object})[side]
    assert at_target is not None and np.allclose(at_target.qd, 0.0, atol=1e-12)


def test_the_shipped_pour_holds_its_manipulation_poses_and_they_survive_toml(tmp_path: object) -> None:
    from pathlib import Path

    taught = load_task("pour", "armar3")
    assert {taught.hand("left").object, taught.hand("right").object} == {"cup", "carton"}
    for name in ("cup_pour", "carton_beside", "carton_ready", "carton_pour"):
        T = taught.pose(name)
        assert T.shape == (4, 4) and np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    path = Path(str(tmp_path)) / "pour.toml"
    path.write_text(dumps(taught))
    again = build(TaughtTask, load_toml(path), source=str(path))
    for name in taught.poses:
        assert np.allclose(again.pose(name), taught.pose(name), atol=1e-12)
    for side in ("left", "right"):  # the relation with the fingers closed too; a task without one reads back None
        held, read = taught.hand(side).held, again.hand(side).held
        assert held is not None and read is not None and np.allclose(read.matrix, held.matrix, atol=1e-12)
    untaught = dataclasses.replace(taught, left=dataclasses.replace(taught.left, held=None))
    path.write_text(dumps(untaught))
    assert "held" not in path.read_text().split("[right]")[0]
    assert build(TaughtTask, load_toml(path), source=str(path)).left.held is None
    with pytest.raises(SettingsError, match="no taught pose 'nowhere'"):
        taught.pose("nowhere")


@pytest.mark.slow
def test_the_pour_end_to_end_grasps_both_objects_pours_into_the_cup_and_reports_it(tmp_path: object) -> None:
    """`dualservo run pour --seed 11`: both grasps, the whole decoupled motion, juice counted into the cup; the
    outputs the issue promises (metrics, the pour figure, the video). (That `run` is the evaluation's trial, metric
    for metric, test_scenarios checks on the wok.)"""
    import json
    from pathlib import Path

    from dualservo.evaluation.spec import TrialSpec
    from dualservo.evaluation.trial import trial_settings
    from dualservo.experiments.report import run_and_report
    from dualservo.experiments.scenarios import SCENARIOS

    out = Path(str(tmp_path))
    spec = TrialSpec("pour", seed=11)
    metrics, written = run_and_report(SCENARIOS["pour"], trial_settings(spec), out, video=True)
    assert {"run.mp4", "metrics.json", "fig8_tcp_distances.png", "pour.png"} <= {p.name for p in written}
    assert metrics["success"], (metrics.get("failure"), metrics.get("unmet"))
    # the simulator's own count, read again here: every particle somewhere, most of them in the cup
    assert metrics["in_cup"] + metrics["spilled"] + metrics["in_carton"] <= metrics["particles"] == 80
    assert metrics["poured"] >= 40 and metrics["poured_fraction"] == pytest.approx(
        metrics["in_cup"] / metrics["poured"], abs=1e-4)
    assert metrics["poured_fraction"] >= 0.9 and metrics["cup_max_tilt_deg"] < 20
    assert all(held["fingers"] and held["thumb"] for held in metrics["objects_held"].values())
    durations = metrics["phase_durations_s"]
    missing = [p for p in ("raise", "bring", "tip", "tilt", "pour", "untilt", "back", "hold") if not durations.get(p)]
    assert not missing, (missing, durations)
    # (the simulator's clipped commands, velocity_clips and position_clips, are not bounded yet: issue 13)
    assert json.loads((out / "metrics.json").read_text()) == json.loads(json.dumps(metrics))


def test_a_motion_s_twist_turns_about_its_pivot_and_the_servo_takes_it_as_feedforward(
        profile: RobotProfile, nominal: NominalModel) -> None:
    """Oracle: a turn about a fixed pivot has angular velocity along the turn's axis at the rate of its profile,
    and the pivot does not move; a servo at its target with a twist as feedforward asks exactly that twist."""
    start = np.eye(4)
    angle, axis = 0.9, np.array([0.6, 0.8, 0.0])
    pivot = np.array([0.03, -0.02, 0.165])
    end = np.eye(4)
    end[:3, :3] = Rotation.from_rotvec(angle * axis).as_matrix()
    end[:3, 3] = pivot - end[:3, :3] @ pivot  # the pivot stays where it was
    motion = Motion(start, end, 2.0, pivot)
    for t in (0.4, 1.0, 1.7):
        twist = motion.twist(t)
        s = t / 2.0
        rate = angle * (30 * s**2 - 60 * s**3 + 30 * s**4) / 2.0  # d/dt of the minimum-jerk profile
        assert np.allclose(twist[3:], rate * axis, atol=1e-6)
        T = motion.at(t)
        pivot_velocity = twist[:3] + np.cross(twist[3:], T[:3, :3] @ pivot)
        assert np.allclose(pivot_velocity, 0.0, atol=1e-6)
    assert np.allclose(motion.twist(0.0), 0.0) and np.allclose(motion.twist(2.5), 0.0)
    settings = load_settings().controller.control
    servo = ArmServo(nominal, "right", settings.arm)
    state = nominal.state(profile.posture("ready"))
    T_tcp = state.T_world(profile.arms["right"].tcp_frame)
    feedforward = np.array([0.01, -0.02, 0.015, 0.1, -0.05, 0.2])
    step = servo.step(state, T_tcp, T_tcp, feedforward=feedforward)
    assert np.allclose(step.dx, feedforward, atol=1e-12)
    J = state.jacobian(profile.arms["right"].tcp_frame, servo.columns)
    assert np.allclose(J @ step.qd, feedforward, atol=2e-3)  # the joints move the hand with the target (damped)


def _pour_tick(pour: DecoupledPour, t: float, hands: dict[Side, np.ndarray],
               views: dict[str, tuple[float, float]]) -> TaskOutput:
    """One tick of DecoupledPour on a scripted estimate: hand poses, and what vision sees of each held object
    ((how far it sticks out of where its hand holds it [m], capture time))."""
    from dualservo.estimation.estimator import Estimate
    from dualservo.estimation.hand import HandEstimate
    from dualservo.perception.objects import HeldView
    from dualservo.tasks.base import TickContext

    hand_estimates = {side: HandEstimate(T, T, np.zeros(3), t, 0.0, 0.001, True) for side, T in hands.items()}
    held = {name: HeldView(name, when, outside, frozenset(SIDES)) for name, (outside, when) in views.items()}
    return pour.step(TickContext(t, np.zeros(3), Estimate(t, hand_estimates, {}, held), {}, True))


def _run_pour(disturb: Callable[[float, str, str, np.ndarray], np.ndarray], until: float = 30.0,
              knock: Callable[[str, dict[Side, np.ndarray]], None] | None = None,
              ) -> tuple[DecoupledPour, list[TaskOutput]]:
    """DecoupledPour against a world that follows its targets exactly (hands move the objects as eq. 6 says);
    ``disturb(t, phase, name, T)`` may move an object from where its hand holds it (vision sees it stick out by
    that distance), ``knock(phase, hands)`` the hands' estimated poses. Returns the task and its outputs."""
    taught = load_task("pour", "armar3")
    pour = DecoupledPour(taught, PourSettings(), lambda q: np.eye(4))
    cup, carton = np.eye(4), np.eye(4)
    cup[:3, 3] = [0.45, 0.10, 0.9]
    carton[:3, 3] = [0.45, -0.15, 0.9]
    held = {side: taught.hand(side).held for side in SIDES}  # T_object_tcp, as taught with the fingers closed
    grips: dict[Side, np.ndarray] = {side: (taught.hand(side).grasp if pose is None else pose).matrix
                                     for side, pose in held.items()}
    objects = {"cup": cup, "carton": carton}
    owner = {taught.hand(side).object: side for side in SIDES}
    outputs = []
    t = 0.0
    while t < until:
        hands = {side: objects[taught.hand(side).object] @ grips[side] for side in SIDES}
        if knock is not None:
            knock(pour.phase, hands)
        views = {name: (float(np.linalg.norm(disturb(t, pour.phase, name, T)[:3, 3] - T[:3, 3])), t - 0.06)
                 for name, T in objects.items()} if pour.held else {}
        out = _pour_tick(pour, t, hands, views)
        outputs.append(out)
        if out.done or out.failure:
            break
        for name in objects:  # the hands carry their objects to the targets at once
            target = out.arm_targets[owner[name]]
            objects[name] = np.array(target)
        t += 0.01
    return pour, outputs


def test_the_pour_runs_through_its_phases_when_the_world_follows() -> None:
    pour, outputs = _run_pour(lambda t, phase, name, T: T)
    phases = [o.phase for o in outputs]
    assert outputs[-1].done and outputs[-1].failure is None
    for phase in ("raise", "bring", "tip", "tilt", "pour", "untilt", "back", "hold"):
        assert phase in phases, phase
    assert pour.max_slip < 1e-9


def test_a_carton_seen_away_from_its_hand_while_tipped_has_slipped_and_the_pour_stops() -> None:
    def slipping(t: float, phase: str, name: str, T: np.ndarray) -> np.ndarray:
        if name == "carton" and phase == "tilt":
            T = np.array(T)
            T[2, 3] -= 0.02  # vision sees it 2 cm lower than the hand holds it
        return T

    pour, outputs = _run_pour(slipping)
    failure = outputs[-1].failure
    assert failure is not None and "carton slipped" in failure and "20 mm further out" in failure
    phases = [o.phase for o in outputs]
    stop = phases.index("tilt") + [p for p in phases[phases.index("tilt"):]].index("untilt")
    assert "pour" not in phases  # it never held the carton over the cup
    assert phases[stop:].count("back") > 0  # tilted back, then upright beside the cup, then it stopped
    # only the third fix in a row stopped it (each new fix counts once; the 60 ms old one is not stale)
    first_tilt = phases.index("tilt")
    assert stop - first_tilt == 3


def test_a_cup_that_is_not_where_it_should_be_stops_the_pour_before_it_spills() -> None:
    tolerance = PourSettings().cup_tolerance

    def knocked(phase: str, hands: dict[Side, np.ndarray]) -> None:
        if phase == "tilt":
            hands["left"] = np.array(hands["left"])
            hands["left"][0, 3] += 1.5 * tolerance  # the cup's hand is knocked aside

    task, outputs = _run_pour(lambda t, phase, name, T: T, knock=knocked)
    out = outputs[-1]
    failure = out.failure
    assert failure is not None and "cup is 30 mm from where it should be" in failure
    events = [e for _, e in task.events]
    stopped = next(k for k, e in enumerate(events) if e.startswith("stopped"))
    assert events[stopped - 1] == "tilt" and events[stopped + 1:] == ["untilt", "back", "hold"]


def test_the_raise_starts_where_the_objects_are_and_lifts_them_smoothly() -> None:
    """The first target is the objects' own pose (eq. 6 at the grasp), not the end of the raise."""
    _, outputs = _run_pour(lambda t, phase, name, T: T, until=0.5)
    taught = load_task("pour", "armar3")
    start = {"cup": [0.45, 0.10, 0.9], "carton": [0.45, -0.15, 0.9]}  # where _run_pour puts them
    for side in ("left", "right"):
        assert np.allclose(outputs[0].arm_targets[side][:3, 3], start[taught.hand(side).object],
                           atol=1e-9)
        heights = [o.arm_targets[side][2, 3] for o in outputs]
        assert np.all(np.diff(heights) >= -1e-12) and max(np.diff(heights)) < 0.002  # no jump in 10 ms


@pytest.mark.slow
def test_a_carton_that_slides_in_the_hand_is_seen_by_the_eyes_and_the_pour_stops() -> None:
    """A real slip, seen by vision in the simulated loop (development seed 1): once the carton tilts, it slides
    2 cm along its own axis in the closed hand (the simulator moves it; its fingers' grip holds it there). The eyes
    see its blob stick out of its silhouette at the held pose, and within a few views the pour stops: the carton
    is tilted back upright. Before the slide the grip's views stay within the tolerance (no false alarm)."""
    from dualservo.evaluation.spec import TrialSpec
    from dualservo.evaluation.trial import trial_settings
    from dualservo.experiments.runner import execute, prepare
    from dualservo.experiments.scenarios import SCENARIOS

    run = prepare(SCENARIOS["pour"], trial_settings(TrialSpec("pour", seed=1)))
    operator, truth = SimOperator(run.backend), SimTruth(run.backend)
    slid: dict[str, float] = {}
    before: list[float] = []
    phases: list[str] = []

    def on_tick(run: object, record: object) -> None:
        phase, time = record.phase, record.time  # type: ignore[attr-defined]
        phases.append(phase)
        if phase == "tilt" and not slid:
            T = truth.T_kitchen_object("carton").copy()
            T[:3, 3] -= 0.02 * T[:3, 2]  # 2 cm towards its base, along its own axis
            operator.place_object("carton", T)
            slid["at"] = time
            before.append(run.controller.task.steps[-1].max_slip)  # type: ignore[attr-defined]

    metrics = execute(run, on_tick=on_tick)
    run.backend.close()
    failure = metrics.get("failure") or ""
    assert slid and "the carton slipped in its hand" in failure, failure
    assert before[0] < PourSettings().slip_tolerance / 2, before  # the grip's views before the slide
    after = phases[phases.index("tilt"):]
    assert "pour" not in after and "untilt" in after  # never held over the cup: tilted back at once
    stop = run.controller.task.steps[-1].events  # type: ignore[attr-defined]
    stopped_at = next(t for t, event in stop if event.startswith("stopped"))
    assert stopped_at - slid["at"] < 0.5, (stopped_at, slid)  # three views at 30 Hz, and the perception's delay
