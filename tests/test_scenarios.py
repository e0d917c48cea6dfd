"""Contract of every registered experiment: deterministic under a seed, finite outputs, the metrics it promises."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dualservo.evaluation.spec import TrialSpec
from dualservo.evaluation.trial import run_trial, trial_settings
from dualservo.experiments.report import run_and_report
from dualservo.experiments.runner import TIMING_KEYS, execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.robot.profile import available_robots
from dualservo.settings import load_settings
from dualservo.tasks.poses import shipped_task

PROMISED = {"success", "failure", "failure_phase", "mode", "tcp_error_mm", "grasp_error", "lift_height_mm",
            "phase_durations_s", "sim_time_s", "wall_time_s", "realtime_factor", "seed", "gap"}


def _first_ticks(name: str, seed: int, ticks: int, robot: str = "armar3") -> list[np.ndarray]:
    scenario = SCENARIOS[name]
    run = prepare(scenario, load_settings(overrides={**scenario.scene(), "seed": seed, "robot": robot}))
    commands = []

    def on_tick(run: object, record: object) -> None:
        command = record.command  # type: ignore[attr-defined]
        commands.append(np.r_[command.arms["left"], command.arms["right"], command.head, command.platform_twist])
        if len(commands) >= ticks:
            raise StopIteration

    with pytest.raises(StopIteration):
        execute(run, on_tick=on_tick)
    run.backend.close()
    return commands


# every scenario on every robot that has its poses shipped (the pour is not designed for PR2)
SHIPPED = [(name, robot) for robot in available_robots() for name in sorted(SCENARIOS)
           if shipped_task(SCENARIOS[name].task_file, robot).is_file()]


@pytest.mark.parametrize(("name", "robot"), SHIPPED)
def test_a_seed_gives_the_same_run_twice(name: str, robot: str) -> None:
    a, b = _first_ticks(name, 5, 250, robot), _first_ticks(name, 5, 250, robot)
    assert all(np.all(np.isfinite(x)) for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = _first_ticks(name, 6, 250, robot)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wok"])  # the pour's own end-to-end test is in test_pour.py
def test_a_run_reports_the_promised_metrics_and_replays_its_trial_exactly(name: str, tmp_path: Path) -> None:
    """`dualservo run NAME --seed S` with video is the evaluation's trial S without video, metric for metric."""
    scenario = SCENARIOS[name]
    spec = TrialSpec(name, seed=11)
    metrics, written = run_and_report(scenario, trial_settings(spec), tmp_path, video=True)
    assert set(metrics) >= PROMISED
    assert json.loads((tmp_path / "metrics.json").read_text()) == json.loads(json.dumps(metrics))
    names = {p.name for p in written}
    assert {"run.mp4", "metrics.json", "fig8_tcp_distances.png", "fig9_left_hand.png"} <= names
    assert metrics["success"], metrics.get("failure")
    trial = run_trial(spec)["metrics"]
    replayed = {k: v for k, v in json.loads(json.dumps(metrics)).items() if k not in TIMING_KEYS}
    assert replayed == {k: v for k, v in trial.items() if k not in TIMING_KEYS}


def test_a_recording_watches_without_changing_the_run(tmp_path: Path) -> None:
    """`run --record FILE.rrd`: a rerun recording with eye images, estimates and truth; the run is the same."""
    spec = TrialSpec("wok", seed=12, time_limit_s=4.0)
    record = tmp_path / "run.rrd"
    metrics, written = run_and_report(SCENARIOS["wok"], trial_settings(spec), tmp_path, video=False, record=record,
                                      time_limit_s=spec.time_limit_s)
    assert record in written and record.stat().st_size > 50_000  # eye images were logged
    trial = run_trial(spec)["metrics"]
    recorded = {k: v for k, v in json.loads(json.dumps(metrics)).items() if k not in TIMING_KEYS}
    assert recorded == {k: v for k, v in trial.items() if k not in TIMING_KEYS}


def test_the_runs_own_limit_check_stops_a_run_beyond_a_limit() -> None:
    """The experiment's check of every tick (not the controller's): oracle, the profile's limits themselves. A
    reading 0.2 deg beyond a joint limit is encoder noise, 0.3 deg beyond fails; so does a command over a speed
    limit, and one at it passes."""
    from dualservo.experiments.runner import _LimitCheck
    from dualservo.model import NominalModel
    from dualservo.records import TickRecord
    from dualservo.robot import Command
    from dualservo.robot.profile import load_profile
    from dualservo.tasks.base import TaskOutput

    profile = load_profile("armar3")
    nominal = NominalModel(profile)
    check = _LimitCheck(profile, nominal.lower, nominal.upper)
    elbow = profile.index(["elbow_l"])[0]

    def tick(q: np.ndarray, command: Command) -> None:
        check(q, TickRecord(1.0, "grasp", TaskOutput(phase="grasp"), command))

    q, still = np.clip(np.zeros(nominal.model.nq), nominal.lower, nominal.upper), Command.zero(profile)
    tick(q, still)
    for beyond, fails in ((0.19, False), (0.3, True)):
        q_out = q.copy()
        q_out[elbow] = nominal.upper[elbow] + np.radians(beyond)
        if fails:
            with pytest.raises(AssertionError, match="left arm beyond its joint limits"):
                tick(q_out, still)
        else:
            tick(q_out, still)
    fastest = profile.arm_max_velocity("right")
    at_limit = Command(arms={"left": np.zeros(7), "right": fastest}, head=still.head, hip=still.hip,
                       platform_twist=still.platform_twist, hands=still.hands)
    tick(q, at_limit)
    over = Command(arms={"left": np.zeros(7), "right": fastest * 1.01}, head=still.head, hip=still.hip,
                   platform_twist=still.platform_twist, hands=still.hands)
    with pytest.raises(AssertionError, match="right arm command beyond its velocity limits"):
        tick(q, over)
    head = Command(arms=still.arms, head=profile.head_max_velocity * 1.01, hip=still.hip,
                   platform_twist=still.platform_twist, hands=still.hands)
    with pytest.raises(AssertionError, match="head command beyond"):
        tick(q, head)
