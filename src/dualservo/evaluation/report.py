"""An evaluation's report: ``report.md`` with plots, and ``summary.json`` for machines.

Rebuilt from the stored trials every time, so a resumed evaluation writes the
same report as an uninterrupted one (wall-clock figures aside).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dualservo.evaluation.store import write_atomic  # noqa: E402
from dualservo.evaluation.summary import BREAKDOWN, POUR_FIELDS, by_mode, grasp_error_values  # noqa: E402
from dualservo.runtime import VISION_MODES  # noqa: E402

SIDES = ("left", "right")
MODE_COLOURS = {"servo": "tab:blue", "kinematic-hands": "tab:orange", "objects-once": "tab:red"}
PHASES = ("search", "drive", "init", "approach", "grasp", "retreat", "relook", "reposition", "close", "lift", "raise",
          "bring", "tip", "tilt", "pour", "untilt", "back", "hold")


def write_report(folder: Path, results: Sequence[dict[str, Any]], summary: dict[str, Any], header: dict[str, Any],
                 ) -> list[Path]:
    """report.md, summary.json and the plots in ``folder``; returns what was written."""
    plots = [p for p in (_success(folder, summary), _grasp_errors(folder, results), _fk_scatter(folder, results),
                         _phases(folder, results)) if p is not None]
    summary_path = folder / "summary.json"
    write_atomic(summary_path, json.dumps({**header, **summary}, indent=2) + "\n")
    report = folder / "report.md"
    write_atomic(report, _markdown(summary, header, [p.name for p in plots]))
    return [report, summary_path, *plots]


def _fmt(value: Any, digits: int = 1) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def _breakdown(summary: dict[str, Any]) -> list[str]:
    """The table of where the grasp error comes from, if the trials have it (runner.grasp_breakdown)."""
    present = [name for name in BREAKDOWN if any(m["grasp_error"][side][f"{name}_mm"]["n"]
                                                 for m in summary["modes"].values() for side in SIDES)]
    if not present:
        return []
    lines = ["", "Where it comes from (median / p90, mm and °): *servo*, the hand's estimated pose on the estimated "
             "object against the taught pose (what the law had left when the fingers closed); *estimate*, that "
             "estimated relative pose against the true one, made of the errors of the fused *hand* (eq. 2) and of "
             "the *object*'s track, each against the truth relative to the platform; *demonstrated*, the true "
             "grasp against where the hand truly was when it was taught (what teach-and-repeat reproduces: a bias of "
             "the robot's own measurement that is the same then and now does not count); *teaching*, the taught "
             "pose against where the hand truly was when it was measured, and *sag*, where it truly was against where "
             "the person put it (it settles when let go). The error against the taught pose is at most servo + "
             "estimate.", "",
             "| mode | hand | n | " + " | ".join(present) + " |", "|---|---|---|" + "---|" * len(present)]
    for mode, m in summary["modes"].items():
        for side in SIDES:
            g = m["grasp_error"][side]
            cells = [f"{_fmt(g[f'{n}_mm']['median'])} / {_fmt(g[f'{n}_mm']['p90'])} mm, "
                     f"{_fmt(g[f'{n}_deg']['median'], 2)} / {_fmt(g[f'{n}_deg']['p90'], 2)}°" for n in present]
            lines.append(f"| {mode} | {side} | {g[f'{present[0]}_mm']['n']} | " + " | ".join(cells) + " |")
    return lines


def _markdown(summary: dict[str, Any], header: dict[str, Any], plots: list[str]) -> str:
    e = header["evaluation"]
    seeds = header["seeds"]
    how = (", heads calibrated" if e["calibrate"] else "") + (", arms calibrated" if e.get("calibrate_arms") else "") \
        + (", taught on each robot" if e.get("teach") else "")
    lines = [f"# Evaluation: {e['scenario']}, gap `{e['gap']}`{how}", "",
             f"`{header['command']}`", "",
             f"{header['trials']} robot draws (seeds {seeds[0]}–{seeds[1]}), each run in every mode below on the "
             f"same draw. dualservo {header['version']}."
             + (f" Runs stopped at {e['time_limit_s']:g} s (shortened)." if e["time_limit_s"] else ""), "",
             "## How often it works", "",
             "| mode | succeeded | rate | 95 % interval (Wilson) | reached the grasp |", "|---|---|---|---|---|"]
    for mode, m in summary["modes"].items():
        lines.append(f"| {mode} | {m['successes']} / {m['trials']} | {100 * m['rate']:.1f} % | "
                     f"{100 * m['ci95'][0]:.1f}–{100 * m['ci95'][1]:.1f} % | {m['reached_grasp']} |")
    lines.append("")
    for mode in summary["modes"]:
        lines.append(f"- **{mode}**: {VISION_MODES[mode].summary}" if mode in VISION_MODES else f"- {mode}")
    for mode, p in summary["paired"].items():
        if not p["draws"]:  # servo did not run beside it
            continue
        lines += ["", f"On the same {p['draws']} draws, servo against {mode}: both succeeded {p['both']}, only servo "
                      f"{p['only_servo']}, only {mode} {p['only_baseline']}, neither {p['neither']}."]
    lines += ["", "## Grasp error", "",
              "True TCP pose when the fingers begin to close, against the taught grasp pose on the true object "
              "(*taught*) and against the pose the teaching was designed for (*design*, the handle itself); *FK* "
              "is the robot's own kinematic error there (nominal model from the encoders against the true TCP, "
              "both relative to the platform): the gap visual servoing has to remove. Median / p90 / max over "
              "the trials that reached the grasp."
              + (" Taught on each robot: *design* is where the person put this robot's hand, *taught* this "
                 "robot's own measurement of it (with its kinematic orientation error; in servo-pose with the "
                 "orientation its balls show)." if e.get("teach") else ""),
              "",
              "| mode | hand | n | taught [mm] | taught [°] | design [mm] | design [°] | FK [mm] | FK [°] |",
              "|---|---|---|---|---|---|---|---|---|"]
    for mode, m in summary["modes"].items():
        for side in SIDES:
            g = m["grasp_error"][side]
            cells = [" / ".join(_fmt(g[f][k]) for k in ("median", "p90", "max")) for f in
                     ("taught_mm", "taught_deg", "design_mm", "design_deg", "fk_mm", "fk_deg")]
            lines.append(f"| {mode} | {side} | {g['taught_mm']['n']} | " + " | ".join(cells) + " |")
    lines += _breakdown(summary)
    if any("pour" in m for m in summary["modes"].values()):
        lines += ["", "## The pour", "",
                  "Per trial, from the simulator's count of the juice's particles at the end: *poured fraction* = in "
                  "the cup / out of the carton; the cup's largest tilt at any time; *slip*: the most that vision "
                  "saw a held object stick out of where its hand holds it beyond how it sat when the bring began "
                  "(before 2026-12-17: its distance from there in whole fits, which never came). Median / p90 / "
                  "max over all trials (one that never poured counts as 0 poured).", "",
                  "| mode | n | poured fraction | in the cup | spilled | left in the carton | cup tilt [°] | "
                  "slip [mm] |", "|---|---|---|---|---|---|---|---|"]
        for mode, m in summary["modes"].items():
            if "pour" not in m:
                continue
            pour = m["pour"]
            cells = [" / ".join(_fmt(pour[f][k], 2 if f == "poured_fraction" else 1) for k in ("median", "p90", "max"))
                     for f in POUR_FIELDS]
            lines.append(f"| {mode} | {pour['poured_fraction']['n']} | " + " | ".join(cells) + " |")
    present = [p for p in PHASES if any(p in m["phase_s"] for m in summary["modes"].values())]
    lines += ["", "## Phase durations", "", "Median robot time per phase [s] over all trials that entered it.", "",
              "| mode | " + " | ".join(present) + " |", "|---|" + "---|" * len(present)]
    for mode, m in summary["modes"].items():
        lines.append(f"| {mode} | " + " | ".join(_fmt(m["phase_s"].get(p, {}).get("median")) for p in present) + " |")
    lines += ["", "## Failures", "", "Each with the command that replays it exactly; add `--record FILE.rrd` to look "
              "inside with the rerun viewer.", ""]
    any_failure = False
    for mode, m in summary["modes"].items():
        if not m["failures"]:
            continue
        any_failure = True
        lines += [f"### {mode}: {len(m['failures'])}", "", "| seed | phase | reason | replay |", "|---|---|---|---|"]
        for f in m["failures"]:
            reason = str(f["reason"]).replace("|", "\\|")
            lines.append(f"| {f['seed']} | {f['phase']} | {reason} | `{f['command']}` |")
        lines.append("")
    if not any_failure:
        lines += ["None.", ""]
    t = header["throughput"]
    lines += ["## Throughput", ""]
    if t["trial_wall_s"]["n"]:
        lines.append(f"Trial wall time median {_fmt(t['trial_wall_s']['median'])} s (max "
                     f"{_fmt(t['trial_wall_s']['max'])} s): {_fmt(t.get('trials_per_minute_per_worker'), 2)} trials "
                     "per minute per worker.")
    for run in t["invocations"]:
        lines.append(f"- ran {run['ran']} trials on {run['workers']} worker(s) ({run['executor']}) in "
                     f"{_fmt(run['elapsed_s'] / 60)} min: {_fmt(run['trials_per_minute'], 2)} trials per minute")
    lines += ["", "## Plots", ""] + [f"![{name}]({name})" for name in plots]
    return "\n".join(lines) + "\n"


def _success(folder: Path, summary: dict[str, Any]) -> Path | None:
    modes = list(summary["modes"])
    if not modes:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 3.2))
    for k, mode in enumerate(modes):
        m = summary["modes"][mode]
        low, high = m["ci95"]
        ax.bar(k, 100 * m["rate"], color=MODE_COLOURS.get(mode, "0.5"), width=0.6)
        ax.errorbar(k, 100 * m["rate"], yerr=[[100 * (m["rate"] - low)], [100 * (high - m["rate"])]], color="k",
                    capsize=6)
        ax.text(k, 2, f"{m['successes']}/{m['trials']}", ha="center", color="white", fontsize=9)
    ax.set_xticks(range(len(modes)), modes)
    ax.set_ylim(0, 105)
    ax.set_ylabel("succeeded [%]")
    ax.set_title("success rate with 95 % Wilson interval", fontsize=10)
    return _save(fig, folder / "success.png")


def _grasp_errors(folder: Path, results: Sequence[dict[str, Any]]) -> Path | None:
    groups = by_mode(results)
    if not any(grasp_error_values(g, "left", "taught_mm") for g in groups.values()):
        return None
    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5))
    panels = (("taught_mm", "against the taught pose [mm]"), ("taught_deg", "against the taught pose [°]"),
              ("design_mm", "against the designed pose [mm]"), ("design_deg", "against the designed pose [°]"))
    for ax, (name, title) in zip(axes.flat, panels, strict=True):
        data, labels, colours = [], [], []
        for mode, group in groups.items():
            for side in SIDES:
                data.append(grasp_error_values(group, side, name))
                labels.append(f"{mode}\n{side}")
                colours.append(MODE_COLOURS.get(mode, "0.5"))
        positions = np.arange(len(data))
        box = ax.boxplot([d if d else [np.nan] for d in data], positions=positions, widths=0.6, patch_artist=True,
                         showfliers=False)
        for patch, colour in zip(box["boxes"], colours, strict=True):
            patch.set_facecolor(colour)
            patch.set_alpha(0.35)
        rng = np.random.default_rng(0)  # horizontal jitter of the dots only
        for k, d in enumerate(data):
            ax.plot(k + rng.uniform(-0.15, 0.15, len(d)), d, ".", color=colours[k], ms=3)
        ax.set_xticks(positions, labels, fontsize=7)
        ax.set_title(title, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("true grasp error when the fingers close", fontsize=10)
    return _save(fig, folder / "grasp_errors.png")


def _fk_scatter(folder: Path, results: Sequence[dict[str, Any]]) -> Path | None:
    groups = by_mode(results)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    drawn = False
    for mode, group in groups.items():
        for side, marker in zip(SIDES, ("o", "^"), strict=True):
            fk = grasp_error_values(group, side, "fk_mm")
            error = grasp_error_values(group, side, "taught_mm")
            if fk:
                drawn = True
                ax.scatter(fk, error, s=12, marker=marker, color=MODE_COLOURS.get(mode, "0.5"), alpha=0.7,
                           label=f"{mode}, {side}")
    if not drawn:
        plt.close(fig)
        return None
    limit = ax.get_xlim()[1]
    ax.plot([0, limit], [0, limit], "k:", lw=0.8, label="grasp error = FK error")
    ax.set_xlabel("robot's own FK error at the grasp [mm]")
    ax.set_ylabel("true grasp error [mm]")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, folder / "fk_vs_grasp.png")


def _phases(folder: Path, results: Sequence[dict[str, Any]]) -> Path | None:
    groups = by_mode(results)
    present = [p for p in PHASES if any(p in r["metrics"].get("phase_durations_s", {}) for r in results)]
    if not present:
        return None
    fig, ax = plt.subplots(figsize=(9, 3.6))
    width = 0.8 / max(len(groups), 1)
    for j, (mode, group) in enumerate(groups.items()):
        data = [[r["metrics"]["phase_durations_s"][p] for r in group if p in r["metrics"].get("phase_durations_s", {})]
                or [np.nan] for p in present]
        positions = np.arange(len(present)) + (j - (len(groups) - 1) / 2) * width
        box = ax.boxplot(data, positions=positions, widths=width * 0.9, patch_artist=True, showfliers=True,
                         flierprops={"markersize": 2})
        for patch in box["boxes"]:
            patch.set_facecolor(MODE_COLOURS.get(mode, "0.5"))
            patch.set_alpha(0.5)
        ax.plot([], [], "s", color=MODE_COLOURS.get(mode, "0.5"), label=mode)
    ax.set_xticks(range(len(present)), present)
    ax.set_ylabel("robot time [s]")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title("time spent in each phase", fontsize=10)
    return _save(fig, folder / "phases.png")


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
