"""Run an experiment and write what it produced: metrics.json, the figures, the video."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dualservo.experiments.plots import plot_left_hand, plot_platform, plot_tcp_distances
from dualservo.experiments.runner import execute, prepare
from dualservo.experiments.scenario import Scenario
from dualservo.settings import Settings


def run_and_report(scenario: Scenario, settings: Settings, out: Path, open_loop: bool = False, video: bool = True,
                   task_file: str | None = None) -> tuple[dict[str, Any], list[Path]]:
    out.mkdir(parents=True, exist_ok=True)
    run = prepare(scenario, settings, open_loop=open_loop, task_file=task_file)
    recorder = None
    if video:
        from dualservo.experiments.video import VideoRecorder

        recorder = VideoRecorder(run, out / "run.mp4")
    metrics = execute(run, on_tick=recorder)
    written = []
    if recorder is not None:
        written.append(recorder.close())
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    written.append(metrics_path)
    for plot, name in ((plot_platform, "fig7_platform.png"), (plot_tcp_distances, "fig8_tcp_distances.png"),
                       (plot_left_hand, "fig9_left_hand.png")):
        path = plot(run, out / name)
        if path is not None:
            written.append(path)
    run.backend.close()
    return metrics, written
