"""Run an experiment and write what it produced: metrics.json, the figures, the video, a recording."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dualservo.experiments.plots import plot_left_hand, plot_platform, plot_tcp_distances
from dualservo.experiments.runner import Run, execute, prepare
from dualservo.experiments.scenario import Scenario
from dualservo.runtime import TickRecord
from dualservo.settings import Settings


def run_and_report(scenario: Scenario, settings: Settings, out: Path, mode: str = "servo", video: bool = True,
                   task_file: str | None = None, record: Path | None = None,
                   time_limit_s: float | None = None) -> tuple[dict[str, Any], list[Path]]:
    """One run with its observers. The video and the recording watch; neither changes the run."""
    out.mkdir(parents=True, exist_ok=True)
    run = prepare(scenario, settings, mode=mode, task_file=task_file)
    observers: list[Any] = []
    if video:
        from dualservo.experiments.video import VideoRecorder

        observers.append(VideoRecorder(run, out / "run.mp4"))
    if record is not None:
        from dualservo.experiments.recording import RerunRecorder

        observers.append(RerunRecorder(run, record))

    def on_tick(run: Run, tick: TickRecord) -> None:
        for observer in observers:
            observer(run, tick)

    try:
        metrics = execute(run, on_tick=on_tick if observers else None, time_limit_s=time_limit_s)
    finally:
        written = [observer.close() for observer in observers]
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
