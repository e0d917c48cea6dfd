"""``dualservo evaluate``: many robot draws, every mode on each, results stored as they end, one report.

For each seed the same draw (robot, object placement, start pose) is run with
visual servoing and with each baseline. Finished trials are written at once
(``store``); ``resume`` skips them, so a killed evaluation loses at most the
trials that were running. The report is rebuilt from all stored trials of the
requested seeds.
"""

from __future__ import annotations

import sys
import time as wallclock
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dualservo import __version__
from dualservo.errors import DualservoError, unknown_choice
from dualservo.evaluation.executors import Executor, TrialFunction, make_executor
from dualservo.evaluation.report import write_report
from dualservo.evaluation.spec import TrialSpec
from dualservo.evaluation.store import ResultStore, identity
from dualservo.evaluation.summary import summarize, throughput
from dualservo.evaluation.trial import run_trial
from dualservo.runtime import VISION_MODES


@dataclass(frozen=True, slots=True)
class EvaluationPlan:
    scenario: str
    trials: int
    first_seed: int = 0
    gap: str = "default"
    calibrate: bool = False
    modes: tuple[str, ...] = ("servo", "kinematic-hands")
    settings_file: str | None = None
    time_limit_s: float | None = None
    teach: bool = False  # teach the poses on each robot first (the paper's protocol); else the shipped file
    robot: str | None = None  # a robot name or profile path; None: the settings' (ARMAR-III by default)
    calibrate_arms: bool = False  # calibrate each robot's arms first (`calibrate arms`)

    def __post_init__(self) -> None:
        from dualservo.experiments.scenarios import SCENARIOS

        if self.scenario not in SCENARIOS:
            raise DualservoError(unknown_choice("experiment", self.scenario, SCENARIOS))
        if self.trials < 1:
            raise DualservoError(f"--trials must be at least 1, got {self.trials}")
        if not self.modes:
            raise DualservoError("no mode to run: --modes needs at least one of " + ", ".join(VISION_MODES))
        for mode in self.modes:
            if mode not in VISION_MODES:
                raise DualservoError(unknown_choice("mode", mode, VISION_MODES))
        if self.settings_file is not None and not Path(self.settings_file).is_file():
            raise DualservoError(f"--settings: no such file: {self.settings_file}")

    @property
    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.trials)

    def specs(self) -> list[TrialSpec]:
        """Seed by seed, every mode on the same draw."""
        return [TrialSpec(self.scenario, seed, mode, self.gap, self.calibrate, self.settings_file, self.time_limit_s,
                          self.teach, self.robot, self.calibrate_arms) for seed in self.seeds for mode in self.modes]

    def identity(self) -> dict[str, Any]:
        return identity(self.scenario, self.gap, self.calibrate, self.time_limit_s, self.settings_file, self.teach,
                        self.robot, self.calibrate_arms)


@dataclass(frozen=True, slots=True)
class EvaluationOutcome:
    summary: dict[str, Any]
    written: list[Path]
    ran: int  # trials run by this invocation
    skipped: int  # found finished and kept (resume)


def evaluate(plan: EvaluationPlan, out: Path, workers: int = 1, ray_address: str | None = None, resume: bool = False,
             command: str = "", progress: bool = True, function: TrialFunction = run_trial,
             on_result: Callable[[dict[str, Any]], None] | None = None, report_only: bool = False,
             ) -> EvaluationOutcome:
    """Run what is not done yet, store each trial as it ends, then write the report.

    ``report_only`` runs nothing: the report covers the trials stored so far (look at an evaluation that is
    still running, or rebuild a report).
    """
    store = ResultStore(out, plan.identity(), resume or report_only)
    specs = plan.specs()
    if report_only:
        specs = [spec for spec in specs if store.done(spec)]
        if not specs:
            raise DualservoError(f"{out} holds no finished trials of these seeds yet")
    todo = [spec for spec in specs if not store.done(spec)]
    start = wallclock.perf_counter()
    executor: Executor | None = make_executor(workers, ray_address) if todo else None
    try:
        if executor is not None:
            _run(executor, function, todo, store, progress, on_result)
    finally:
        if executor is not None:
            executor.close()
    elapsed = wallclock.perf_counter() - start
    if todo:
        assert executor is not None
        store.log_invocation({"ran": len(todo), "workers": workers, "executor": executor.name,
                              "elapsed_s": round(elapsed, 1),
                              "trials_per_minute": round(60.0 * len(todo) / elapsed, 2)})
    results = [store.load(spec) for spec in specs]
    summary = summarize(results)
    seeds = sorted({spec.seed for spec in specs})
    header = {"evaluation": plan.identity(), "command": command, "version": __version__,
              "seeds": [min(seeds), max(seeds)], "trials": len(seeds), "modes": list(plan.modes),
              "throughput": throughput(results, store.invocations())}
    written = write_report(out, results, summary, header)
    return EvaluationOutcome(summary, written, len(todo), len(specs) - len(todo))


def _run(executor: Executor, function: TrialFunction, todo: Sequence[TrialSpec], store: ResultStore, progress: bool,
         on_result: Callable[[dict[str, Any]], None] | None) -> None:
    from tqdm import tqdm

    failures = 0
    with tqdm(total=len(todo), unit="trial", disable=not progress, file=sys.stderr, dynamic_ncols=True) as bar:
        for result in executor.run(function, todo):
            store.write(result)
            failures += not result["metrics"].get("success")
            bar.set_postfix_str(f"{failures} failed", refresh=False)
            bar.update(1)
            if on_result is not None:
                on_result(result)
