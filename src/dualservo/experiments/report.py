"""Run an experiment and write what it produced: metrics.json, the figures, the video, a recording."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from dualservo.experiments.plots import plot_left_hand, plot_platform, plot_pour, plot_tcp_distances
from dualservo.experiments.runner import Run, execute, prepare
from dualservo.experiments.scenario import Scenario
from dualservo.runtime import TickRecord
from dualservo.settings import Settings


def run_and_report(scenario: Scenario, settings: Settings, out: Path, mode: str = "servo", video: bool = True,
                   task_file: str | None = None, record: Path | None = None,
                   time_limit_s: float | None = None, progress: bool = False) -> tuple[dict[str, Any], list[Path]]:
    """One run with its observers. The video, the recording and the progress bar watch; none changes the run."""
    out.mkdir(parents=True, exist_ok=True)
    run = prepare(scenario, settings, mode=mode, task_file=task_file)
    observers: list[Any] = []
    if video:
        from dualservo.experiments.video import VideoRecorder

        observers.append(VideoRecorder(run, out / "run.mp4"))
    if record is not None:
        from dualservo.experiments.recording import RerunRecorder

        observers.append(RerunRecorder(run, record))

    from tqdm import tqdm

    end = scenario.timeout_s if time_limit_s is None else min(scenario.timeout_s, time_limit_s)
    bar = tqdm(total=round(end), unit="s", desc="robot time", disable=not progress, leave=False,
               bar_format="{desc}: {n:.0f}/{total:.0f} s |{bar}| {elapsed} (at most {remaining} left){postfix}")

    def on_tick(run: Run, tick: TickRecord) -> None:
        for observer in observers:
            observer(run, tick)
        if tick.time >= bar.n + 1.0:
            bar.set_postfix_str(tick.phase, refresh=False)
            bar.update(int(tick.time - bar.n))

    try:
        metrics = execute(run, on_tick=on_tick if observers or progress else None, time_limit_s=time_limit_s)
    finally:
        bar.close()
        written = [observer.close() for observer in observers]
    metrics_path = out / "metrics.json"
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")
    written.append(metrics_path)
    for plot, name in ((plot_platform, "fig7_platform.png"), (plot_tcp_distances, "fig8_tcp_distances.png"),
                       (plot_left_hand, "fig9_left_hand.png"), (plot_pour, "pour.png")):
        path = plot(run, out / name)
        if path is not None:
            written.append(path)
    run.backend.close()
    return metrics, written
