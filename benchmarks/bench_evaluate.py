"""Evaluation throughput: trials per minute with 1 and with 2 local workers, on the same trials.

Run: ``.venv/bin/python benchmarks/bench_evaluate.py`` (or ``make bench``). Prints figures; asserts nothing.
The trials are wok runs shortened to ``--time-limit`` seconds of robot time (search, drive, the start of the
grasp: every part of the loop), so that the figure takes about two minutes; a whole trial costs about as much
per simulated second.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from dualservo.evaluation.evaluate import EvaluationPlan, evaluate


def trials_per_minute(workers: int, seeds: int, time_limit_s: float) -> tuple[float, int]:
    plan = EvaluationPlan("wok", seeds, first_seed=5000, time_limit_s=time_limit_s)
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        outcome = evaluate(plan, Path(folder) / "ev", workers=workers, progress=False)
        elapsed = time.perf_counter() - start
    return 60.0 * outcome.ran / elapsed, outcome.ran


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=4, help="robot draws; each runs servo and kinematic-hands")
    parser.add_argument("--time-limit", type=float, default=12.0, help="[s] of robot time per trial")
    args = parser.parse_args()
    rates = {}
    for workers in (1, 2):
        rate, ran = trials_per_minute(workers, args.seeds, args.time_limit)
        rates[workers] = rate
        print(f"evaluation, {workers} worker(s): {rate:.2f} trials per minute ({ran} trials of "
              f"{args.time_limit:g} s robot time)")
    print(f"2 workers / 1 worker: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
