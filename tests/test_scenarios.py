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
