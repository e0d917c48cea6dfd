"""The wok experiment end to end (paper V-A; issue acceptance).

The trials are long; CI runs a reduced number of seeds. Set DUALSERVO_TRIALS=10
for the full table of the acceptance criteria.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from dualservo.evaluation.trials import run_trials
from dualservo.experiments.runner import Run, execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.runtime import TickRecord
from dualservo.sim.operator import SimOperator

TRIALS = int(os.environ.get("DUALSERVO_TRIALS", "2"))
WOK = SCENARIOS["wok"]


@pytest.mark.slow
def test_visual_servoing_beats_the_open_loop_baseline() -> None:
    """Every tick of every run also asserts joint and velocity limits (runner.execute)."""
    servo = run_trials(WOK, range(TRIALS))
    baseline = run_trials(WOK, range(TRIALS), open_loop=True)
    print("\n" + servo.text() + "\n\n" + baseline.text())
    assert servo.successes == TRIALS
    for side in ("left", "right"):
        assert servo.median_grasp_error(side) <= 6.0
    open_loop_errors = np.concatenate([baseline.grasp_errors(s) for s in ("left", "right")])
    assert baseline.successes < servo.successes or np.median(open_loop_errors) >= 15.0
    if open_loop_errors.size:
        assert np.median(open_loop_errors) >= 15.0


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
                self.contact = run.truth.T_world_tcp("left")[:3, 3].copy()
            return
        elapsed = record.time - self.start
        advance = self.speed * min(elapsed, self.duration) - self.speed * max(elapsed - self.duration, 0.0)
        assert self.contact is not None
        moved = (run.truth.T_world_tcp("left")[:3, 3] - self.contact) @ self.direction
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
