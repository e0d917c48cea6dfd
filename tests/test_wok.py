"""The wok experiment end to end (paper V-A; issue acceptance).

The trials are long; CI runs a reduced number of seeds (development seeds from 0).
The reported figures come from `dualservo evaluate` on seeds nobody tuned on
(docs/results/); DUALSERVO_TRIALS=10 runs more here.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from dualservo.evaluation.evaluate import EvaluationPlan, evaluate
from dualservo.experiments.runner import Run, execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.runtime import TickRecord
from dualservo.sim.operator import SimOperator

TRIALS = int(os.environ.get("DUALSERVO_TRIALS", "2"))
WOK = SCENARIOS["wok"]


@pytest.mark.slow
def test_visual_servoing_beats_kinematic_hands_on_the_same_draws(tmp_path: Path) -> None:
    """Every tick of every run also asserts joint and velocity limits (a violation fails the trial). The hands'
    orientation from vision (servo-pose) brings the true hand orientation closer to the taught one than FK's."""
    plan = EvaluationPlan("wok", TRIALS, first_seed=0, modes=("servo", "servo-pose", "kinematic-hands"))
    summary = evaluate(plan, tmp_path, workers=2, progress=False).summary
    print("\n" + (tmp_path / "report.md").read_text())
    servo, pose = summary["modes"]["servo"], summary["modes"]["servo-pose"]
    assert servo["successes"] == TRIALS, servo["failures"]
    assert pose["successes"] == TRIALS, pose["failures"]
    for side in ("left", "right"):
        assert servo["grasp_error"][side]["taught_mm"]["median"] <= 6.0
        assert pose["grasp_error"][side]["taught_mm"]["median"] <= 6.0
    turned = {mode: [summary["modes"][mode]["grasp_error"][s]["taught_deg"]["median"] for s in ("left", "right")]
              for mode in ("servo", "servo-pose")}
    assert np.mean(turned["servo-pose"]) < np.mean(turned["servo"]), turned
    for path in (tmp_path / "trials").glob("*.json"):  # the baseline never used a marker, servo did
        result = json.loads(path.read_text())
        fixes = sum(result["metrics"]["hand_fixes"].values())
        assert fixes == 0 if result["spec"]["mode"] == "kinematic-hands" else fixes > 100, path.name
        pose_fixes = sum(result["metrics"]["hand_pose_fixes"].values())
        assert pose_fixes > 100 if result["spec"]["mode"] == "servo-pose" else pose_fixes == 0, path.name
    results = [json.loads(p.read_text()) for p in (tmp_path / "trials").glob("*kinematic-hands.json")]
    errors = [r["metrics"]["grasp_error"][s]["taught_mm"] for r in results if r["metrics"]["grasp_error"]
              for s in ("left", "right")]
    assert not errors or np.median(errors) >= 10.0  # kinematics alone: about the FK error


class Person:
    """Pushes the left hand, like a hand pressing into it: a stiff spring whose end advances, then withdraws."""

    def __init__(self, direction: np.ndarray, stiffness: float = 600.0, speed: float = 0.08,
                 duration: float = 1.0) -> None:
        self.direction = direction / np.linalg.norm(direction)
        self.stiffness = stiffness
        self.speed = speed
        self.duration = duration
        self.start: float | None = None
        self.contact: np.ndarray | None = None
        self.forces: list[float] = []
        self.sensed: list[float] = []

    def __call__(self, run: Run, record: TickRecord) -> None:
        operator = SimOperator(run.backend)
        if self.start is None:
            if record.phase == "approach" and record.output.stages.get("left") == "pre" and \
                    record.position_error.get("left", 1.0) < 0.08:
                self.start = record.time
                self.contact = run.truth.T_kitchen_tcp("left")[:3, 3].copy()
            return
        elapsed = record.time - self.start
        advance = self.speed * min(elapsed, self.duration) - self.speed * max(elapsed - self.duration, 0.0)
        assert self.contact is not None
        moved = (run.truth.T_kitchen_tcp("left")[:3, 3] - self.contact) @ self.direction
        force = self.stiffness * max(advance - moved, 0.0)
        operator.push("hand_l", force * self.direction)
        if elapsed < 2 * self.duration + 0.5:
            self.forces.append(force)
            self.sensed.append(float(np.linalg.norm(record.forces["left"])))


@pytest.mark.slow
def test_a_pushed_hand_gives_way_and_the_grasp_still_succeeds() -> None:
    run = prepare(WOK, seed=3)
    person = Person(np.array([0.0, 0.3, 1.0]))  # up and outwards, into the left hand
    metrics = execute(run, on_tick=person)
    threshold = run.settings.control.force.safety_threshold
    print(f"\npush: largest force {max(person.forces):.1f} N (threshold {threshold:.0f} N), "
          f"largest sensed {max(person.sensed):.1f} N; success {metrics['success']}")
    assert person.start is not None and max(person.forces) > threshold  # the push really pushed
    assert max(person.forces) <= 1.2 * threshold
    assert metrics["success"]


class Shove:
    """The simulated person slides the wok along the counter while the hands approach it (a push, not a
    change to the controller), or carries it away out of reach."""

    def __init__(self, force: np.ndarray | None = None, duration: float = 0.4, carry_to: tuple | None = None) -> None:
        self.force, self.duration, self.carry_to = force, duration, carry_to
        self.start: float | None = None
        self.moved_at: float | None = None
        self.T_before: np.ndarray | None = None
        self.slid = float("nan")  # [m] how far the wok went, 2 s after the push began

    def __call__(self, run: Run, record: TickRecord) -> None:
        on_the_way = record.phase == "approach" and record.output.stages.get("left") == "pre" and \
            min(record.position_error.values(), default=1.0) < 0.15  # the hands are on their way, close
        if self.start is None and on_the_way:
            self.start, self.T_before = record.time, run.truth.T_kitchen_object("wok")
            if self.carry_to is not None:
                T = self.T_before.copy()
                T[:2, 3] = self.carry_to
                SimOperator(run.backend).place_object("wok", T)
                self.moved_at = record.time
        if self.start is not None and self.force is not None:
            pushing = record.time - self.start < self.duration
            SimOperator(run.backend).push("wok", self.force if pushing else np.zeros(3))
        if self.T_before is not None and np.isnan(self.slid) and record.time - self.start >= 2.0:
            self.slid = float(np.linalg.norm(run.truth.T_kitchen_object("wok")[:2, 3] - self.T_before[:2, 3]))


@pytest.mark.slow
def test_a_wok_slid_away_while_the_hands_approach_is_still_grasped() -> None:
    run = prepare(WOK, seed=4)
    shove = Shove(force=np.array([0.0, 13.0, 0.0]), duration=0.25)  # along the counter, past static friction
    metrics = execute(run, on_tick=shove)
    moved = shove.slid
    print(f"\nshove: the wok slid {moved * 1e3:.0f} mm; {metrics['failure'] or 'success'}; "
          f"phases {metrics['phase_durations_s']}")
    assert 0.02 <= moved <= 0.08  # it really slid a few centimetres
    assert metrics["success"], metrics["failure"]


@pytest.mark.slow
def test_a_wok_carried_out_of_reach_ends_in_a_safe_stop_that_says_why() -> None:
    run = prepare(WOK, seed=4)
    shove = Shove(carry_to=(0.95, 0.0))  # to the back of the counter
    metrics = execute(run, on_tick=shove)
    assert shove.moved_at is not None
    print(f"\ncarried away: {metrics['failure']} (after {metrics['sim_time_s'] - shove.moved_at:.1f} s)")
    assert not metrics["success"] and metrics["failure"]
    assert "attempt" in metrics["failure"] or "reach" in metrics["failure"]
    assert metrics["back_offs"] and all(b.startswith("attempt ") for b in metrics["back_offs"])  # the way back
    assert metrics["sim_time_s"] - shove.moved_at < 45.0  # a bounded time, not the run's timeout
    assert max(metrics["max_true_contact_force_n"].values()) < 20.0


@pytest.mark.slow
@pytest.mark.parametrize(("position", "yaw_deg"), [((0.58, -0.40), 25.0)] + ([((0.56, 0.45), -30.0)] if TRIALS > 2
                                                                           else []))
def test_a_wok_turned_and_placed_elsewhere_along_the_counter_is_grasped(position: tuple, yaw_deg: float) -> None:
    """The placement comes from the settings (scenario, then these), as a user's file would give it."""
    from dualservo.settings import load_settings

    wok = {"position": list(position), "yaw_deg": yaw_deg, "position_jitter": [0.0, 0.0], "yaw_jitter_deg": 0.0}
    settings = load_settings(overrides={"seed": 7, "scene.objects.wok": wok}, defaults=WOK.scene())
    assert settings.scene.objects["wok"].yaw_deg == yaw_deg
    metrics = execute(prepare(WOK, settings))
    print(f"\nwok at {position} turned {yaw_deg:+.0f} deg: {metrics['failure'] or 'success'}, grasp error "
          f"{ {s: e['taught_mm'] for s, e in (metrics['grasp_error'] or {}).items()} } mm")
    assert metrics["success"], metrics["failure"]


@pytest.mark.slow
def test_where_frames_are_drawn_and_perceived_changes_nothing_in_a_run() -> None:
    """Oracle: the serial path that draws every frame at capture and perceives it in the loop. The first 14 s of
    a run (search, drive, the grasp begun) must give the same command at every tick when frames are drawn on
    demand (far fewer of them), when they are drawn ahead in a second process, and when they are perceived in
    a process of their own (the default); drawn ahead, only the frames the commands said are wanted."""
    from dualservo.settings import load_settings

    paths = {"every": {"sim.frames": "every", "perception.worker": "inline"},
             "on_demand": {"sim.frames": "on_demand"}, "ahead": {"sim.frames": "ahead"}}
    runs, commands = {}, {}
    for path, overrides in paths.items():
        settings = load_settings(overrides={"seed": 3, **overrides}, defaults=WOK.scene())
        runs[path] = prepare(WOK, settings)
        sent: list[np.ndarray] = []
        commands[path] = sent

        def keep(run: Run, record: TickRecord, sent: list[np.ndarray] = sent) -> None:
            c = record.command
            sent.append(np.concatenate([*c.arms.values(), c.head, c.platform_twist, list(c.hands.values())]))

        execute(runs[path], on_tick=keep, time_limit_s=14.0)
        runs[path].backend.close()
    stats = {path: run.backend.stats for path, run in runs.items()}
    worker = {path: run.controller.timing.perception_worker for path, run in runs.items()}
    print(f"\nframes drawn: {stats['every'].frames_drawn} at capture, {stats['on_demand'].frames_drawn} on demand "
          f"(of {stats['on_demand'].frames_captured}), {stats['ahead'].frames_drawn} ahead; phase reached "
          f"{runs['on_demand'].trace.phase[-1]}; perception {worker['every']:.2f} s in the loop, "
          f"{worker['on_demand']:.2f} s in its process")
    assert len(commands["every"]) == len(commands["on_demand"]) == len(commands["ahead"]) > 1000
    np.testing.assert_array_equal(np.array(commands["every"]), np.array(commands["on_demand"]))
    np.testing.assert_array_equal(np.array(commands["every"]), np.array(commands["ahead"]))
    assert stats["on_demand"].frames_captured == stats["every"].frames_drawn
    assert stats["on_demand"].frames_drawn < 0.8 * stats["every"].frames_drawn
    # ahead, only the frames the controller said it would look at are drawn: about those it looks at
    assert stats["on_demand"].frames_drawn <= stats["ahead"].frames_drawn <= 1.1 * stats["on_demand"].frames_drawn
    assert runs["on_demand"].controller.pipeline.in_process and not runs["every"].controller.pipeline.in_process
