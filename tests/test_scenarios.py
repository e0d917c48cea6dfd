"""Contract of every registered experiment: deterministic under a seed, finite outputs, the metrics it promises."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dualservo.experiments.runner import execute, prepare
from dualservo.experiments.scenarios import SCENARIOS

PROMISED = {"success", "tcp_error_mm", "lift_height_mm", "phase_durations_s", "sim_time_s", "wall_time_s",
            "realtime_factor", "seed", "gap"}


def _first_ticks(name: str, seed: int, ticks: int) -> list[np.ndarray]:
    run = prepare(SCENARIOS[name], seed=seed)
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


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_seed_gives_the_same_run_twice(name: str) -> None:
    a, b = _first_ticks(name, 5, 250), _first_ticks(name, 5, 250)
    assert all(np.all(np.isfinite(x)) for x in a)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = _first_ticks(name, 6, 250)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_a_run_reports_the_promised_metrics(name: str, tmp_path: object) -> None:
    from pathlib import Path

    from dualservo.experiments.report import run_and_report
    from dualservo.settings import load_settings

    scenario = SCENARIOS[name]
    metrics, written = run_and_report(scenario, load_settings(overrides=dict(scenario.scene())), Path(str(tmp_path)),
                                      video=True)
    assert set(metrics) >= PROMISED
    assert json.loads((Path(str(tmp_path)) / "metrics.json").read_text()) == json.loads(json.dumps(metrics))
    names = {p.name for p in written}
    assert {"run.mp4", "metrics.json", "fig8_tcp_distances.png", "fig9_left_hand.png"} <= names
    assert metrics["success"], metrics.get("failure")
