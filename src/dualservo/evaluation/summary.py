"""What many trials add up to: success rates with 95 % intervals, grasp errors, phase durations, failures.

Everything here is a function of the per-trial results alone, so a report
rebuilt from the stored trials (after a resume, on another machine) is the
same report. Wall-clock figures are kept apart, under ``throughput``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.stats import binomtest

from dualservo.evaluation.spec import TrialSpec
from dualservo.runtime import VISION_MODES

# where the grasp error comes from (runner.grasp_breakdown); trials from before 2026-12-25 do not have them
BREAKDOWN = ("servo", "estimate", "hand", "object", "demonstrated", "teaching", "sag")
ERROR_FIELDS = ("taught_mm", "taught_deg", "design_mm", "design_deg", "fk_mm", "fk_deg",
                *(f"{name}_{unit}" for name in BREAKDOWN for unit in ("mm", "deg")))
POUR_FIELDS = ("poured_fraction", "in_cup", "spilled", "in_carton", "cup_max_tilt_deg", "max_slip_mm")  # the pour's


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate (scipy's); (0, 1) for no trials."""
    if trials == 0:
        return 0.0, 1.0
    ci = binomtest(successes, trials).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def _stats(values: Sequence[float]) -> dict[str, float | int | None]:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return {"n": 0, "median": None, "p90": None, "max": None}
    return {"n": int(a.size), "median": round(float(np.median(a)), 2), "p90": round(float(np.percentile(a, 90)), 2),
            "max": round(float(a.max()), 2)}


def grasp_error_values(results: Sequence[dict[str, Any]], side: str, name: str) -> list[float]:
    """One error field of one hand over the trials that reached the grasp (closed the fingers) and have it."""
    values = []
    for result in results:
        errors = result["metrics"].get("grasp_error")
        if errors is not None and name in errors[side]:
            values.append(float(errors[side][name]))
    return values


def by_mode(results: Sequence[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    """Results per vision mode, visual servoing first, then the baselines; each by seed."""
    order = {name: k for k, name in enumerate(VISION_MODES)}
    groups: dict[str, list[dict[str, Any]]] = {}
    for result in sorted(results, key=lambda r: (order.get(r["spec"]["mode"], len(order)), r["spec"]["seed"])):
        groups.setdefault(result["spec"]["mode"], []).append(result)
    return groups


def summarize(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    modes: dict[str, Any] = {}
    for mode, group in by_mode(results).items():
        successes = sum(1 for r in group if r["metrics"].get("success"))
        low, high = wilson_interval(successes, len(group))
        phases: dict[str, list[float]] = {}
        for r in group:
            for phase, seconds in r["metrics"].get("phase_durations_s", {}).items():
                phases.setdefault(phase, []).append(seconds)
        failures = []
        for r in group:
            m = r["metrics"]
            if not m.get("success"):
                failures.append({"seed": r["spec"]["seed"], "phase": m.get("failure_phase"),
                                 "reason": m.get("failure") or "the success criteria were not met",
                                 "command": TrialSpec.from_dict(r["spec"]).command()})
        modes[mode] = {
            "trials": len(group), "successes": successes, "rate": round(successes / len(group), 4),
            "ci95": [round(low, 4), round(high, 4)],
            "reached_grasp": sum(1 for r in group if r["metrics"].get("grasp_error") is not None),
            "grasp_error": {side: {name: _stats(grasp_error_values(group, side, name)) for name in ERROR_FIELDS}
                            for side in ("left", "right")},
            "phase_s": {phase: _stats(values) for phase, values in sorted(phases.items())},
            "failures": failures,
        }
        poured = [r for r in group if "poured_fraction" in r["metrics"]]
        if poured:  # the pour: how much went where, over every pour trial (one that never poured counts 0)
            modes[mode]["pour"] = {name: _stats([r["metrics"][name] for r in poured
                                                 if r["metrics"].get(name) is not None]) for name in POUR_FIELDS}
    return {"modes": modes, "paired": _paired(results)}


def _paired(results: Sequence[dict[str, Any]]) -> dict[str, dict[str, int]]:
    """Visual servoing against each baseline on the same robot draws."""
    success: dict[str, dict[int, bool]] = {}
    for r in results:
        success.setdefault(r["spec"]["mode"], {})[r["spec"]["seed"]] = bool(r["metrics"].get("success"))
    servo = success.get("servo", {})
    out = {}
    for mode, outcomes in sorted(success.items()):
        if mode == "servo":
            continue
        seeds = sorted(set(servo) & set(outcomes))
        out[mode] = {"draws": len(seeds),
                     "both": sum(servo[s] and outcomes[s] for s in seeds),
                     "only_servo": sum(servo[s] and not outcomes[s] for s in seeds),
                     "only_baseline": sum(outcomes[s] and not servo[s] for s in seeds),
                     "neither": sum(not servo[s] and not outcomes[s] for s in seeds)}
    return out


def throughput(results: Sequence[dict[str, Any]], invocations: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Wall-clock figures (these alone depend on the machine): per trial, and per invocation of the evaluation."""
    walls = [float(r.get("wall_time_s", 0.0)) for r in results]
    out: dict[str, Any] = {"trial_wall_s": _stats(walls), "invocations": list(invocations)}
    if walls:
        out["trials_per_minute_per_worker"] = round(60.0 / float(np.mean(walls)), 2)
    return out
