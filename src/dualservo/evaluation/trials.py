"""Randomized trials of an experiment: many seeds (each a different robot and scene), one table.

Each seed draws a new reality gap (a different robot), new object placements
and a new start pose. Trials run one after another here; they are independent,
so an executor could spread them over processes or machines.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dualservo.experiments.runner import execute, prepare
from dualservo.experiments.scenario import Scenario
from dualservo.settings import load_settings


@dataclass(slots=True)
class TrialTable:
    scenario: str
    open_loop: bool
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def successes(self) -> int:
        return sum(1 for r in self.rows if r.get("success"))

    def grasp_errors(self, side: str) -> np.ndarray:
        """True TCP errors at grasp [mm]; trials that never got there count as missing."""
        values = [r["tcp_error_mm"][side]["grasp"] for r in self.rows]
        return np.array([v for v in values if v is not None], dtype=float)

    def median_grasp_error(self, side: str) -> float:
        errors = self.grasp_errors(side)
        return float(np.median(errors)) if errors.size else float("nan")

    def text(self) -> str:
        mode = "open loop (kinematics only)" if self.open_loop else "visual servoing"
        if self.rows and self.rows[0].get("head_calibrated"):
            mode += ", heads calibrated"
        gaps = sorted({str(r.get("gap")) for r in self.rows})
        mode += f", gap {'/'.join(gaps)}"
        lines = [f"{self.scenario}, {mode}: {self.successes}/{len(self.rows)} succeeded",
                 f"{'seed':>5} {'ok':>3} {'left grasp':>11} {'right grasp':>12} {'lift':>7} {'tilt':>6} "
                 f"{'time':>7}  note"]
        for r in self.rows:
            e = r["tcp_error_mm"]
            fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
            lines.append(f"{r['seed']:>5} {'yes' if r.get('success') else 'no':>3} {fmt(e['left']['grasp']):>11} "
                         f"{fmt(e['right']['grasp']):>12} {r.get('lift_height_held_mm', 0):>7.1f} "
                         f"{fmt(r.get('max_tilt_deg')):>6} {r['sim_time_s']:>7.1f}  {r.get('failure') or ''}")
        lines.append(f"median true TCP error at grasp [mm]: left {self.median_grasp_error('left'):.1f}, "
                     f"right {self.median_grasp_error('right'):.1f}")
        return "\n".join(lines)


def calibrate_robot(seed: int, gap: str | None, folder: Path, views: int = 24) -> Path:
    """Head-eye calibration of the robot a seed stands for (its reality gap), written to ``folder``."""
    from dualservo.calibration.run import calibrate_head
    from dualservo.model import NominalModel
    from dualservo.sim import SimBackend

    overrides: dict[str, Any] = {"seed": seed, "scene.board": {}, "scene.objects": {}}
    if gap is not None:
        overrides["sim.gap.preset"] = gap
    settings = load_settings(overrides=overrides)
    with SimBackend(settings) as backend:
        run = calibrate_head(backend, NominalModel(backend.profile), settings.objects.board, views,
                             np.random.default_rng(seed))
    return run.result.calibration.save(folder / f"head_seed{seed}.toml")


def run_trials(scenario: Scenario, seeds: Iterable[int], open_loop: bool = False, gap: str | None = None,
               progress: Callable[[dict[str, Any]], None] | None = None,
               calibration_folder: Path | None = None) -> TrialTable:
    """One run per seed. With ``calibration_folder`` each robot's head is calibrated first (II-C)."""
    table = TrialTable(scenario.name, open_loop)
    for seed in seeds:
        overrides: dict[str, Any] = {**scenario.scene(), "seed": seed}
        if gap is not None:
            overrides["sim.gap.preset"] = gap
        if calibration_folder is not None:
            overrides["perception.calibration"] = str(calibrate_robot(seed, gap, calibration_folder))
        run = prepare(scenario, load_settings(overrides=overrides), open_loop=open_loop)
        metrics = execute(run)
        run.backend.close()
        metrics["head_calibrated"] = calibration_folder is not None
        table.rows.append(metrics)
        if progress is not None:
            progress(metrics)
    return table


def write_table(table: TrialTable, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    gap = table.rows[0].get("gap", "") if table.rows else ""
    calibrated = "_calibrated" if table.rows and table.rows[0].get("head_calibrated") else ""
    stem = f"{table.scenario}_{'open_loop' if table.open_loop else 'servo'}_{gap}{calibrated}"
    json_path = out / f"{stem}.json"
    json_path.write_text(json.dumps(table.rows, indent=2) + "\n")
    text_path = out / f"{stem}.txt"
    text_path.write_text(table.text() + "\n")
    return [json_path, text_path]
