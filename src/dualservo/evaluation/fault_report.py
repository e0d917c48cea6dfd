"""The fault suite's report: a table (Markdown and JSON) and the safety monitor's states over time, per case."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from dualservo.evaluation.faults import FORCE_MARGIN, FaultCase, case_dict

COLOURS = {"running": "#4caf50", "degraded": "#ffb300", "stopped": "#e53935", "off": "#9e9e9e"}


def _cell(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value).replace("|", "/")


def markdown(rows: Sequence[Mapping[str, Any]], command: str, threshold_n: float) -> str:
    passed = sum(1 for r in rows if r["passed"])
    lines = [
        "# Fault suite: the wok and the pour with one fault each",
        "",
        f"`{command}`",
        "",
        f"Seed {', '.join(sorted({str(r.get('seed')) for r in rows}))}; each fault is timed from a phase of the task "
        "(the *after* of its settings in faults.json).",
        "",
        f"**{passed} of {len(rows)} cases passed.** A case passes when it ends in success, a safe stop or a task",
        "that gave up, each with its reason (a case marked *recoverable* must succeed), and at every tick no motor",
        "stopped at a joint limit (*clips*, the simulator's count), no command beyond its speed limit (*cmd/limit*",
        f"≤ 1), no command that is not finite, and no true contact force on a free hand above {FORCE_MARGIN:.1f} ×",
        f"the {threshold_n:.0f} N threshold outside a push (*free hand*, before the fingers close); a pushed hand",
        "must give way (*gave way*, how far it moved while pushed). *Detect*: from the fault's start to the monitor's",
        "first change of state.",
        "",
        "| case | fault | recoverable | outcome | reason | detect [s] | clips | cmd/limit | NaN cmds | free hand [N] "
        "| pushed [N] | gave way [mm] | passed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        verdict = "yes" if r["passed"] else "**no**: " + "; ".join(r["problems"])
        lines.append(" | ".join([
            f"| {r['case']}", _cell(r["description"]), "yes" if r.get("recoverable") else "", r["outcome"],
            _cell(r.get("reason")), _cell(r.get("time_to_detect_s")), _cell(r.get("position_clips")),
            _cell(r.get("max_command_ratio"), 3), _cell(r.get("nan_commands")),
            _cell(r.get("max_free_hand_force_n"), 1),
            _cell(r.get("max_push_force_n"), 1), _cell(r.get("gave_way_mm"), 1), verdict]) + " |")
    lines += ["", "The monitor's states over robot time, with each fault's window: [timeline.png](timeline.png)", ""]
    return "\n".join(lines)


def timeline_figure(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(10, 0.38 * len(rows) + 1.4))
    for k, row in enumerate(rows):
        y = len(rows) - 1 - k
        changes = row.get("timeline") or []
        end = row.get("sim_time_s") or (changes[-1][0] if changes else 0.0)
        for (t0, state), nxt in zip(changes, [*changes[1:], (end, None)], strict=True):
            ax.barh(y, max(nxt[0] - t0, 0.01), left=t0, height=0.6, color=COLOURS.get(state, "#9e9e9e"))
        for window in row.get("windows") or []:
            start = window["start_s"]
            if start is None:  # timed from a phase that never came
                continue
            duration = max(min(window["end_s"], end) - start, 0.05)  # to the run's end
            ax.barh(y, duration, left=start, height=0.8, fill=False, hatch="///", edgecolor="black", linewidth=0.6)
        ax.text(end + 0.2, y, row["outcome"] + ("" if row["passed"] else " (failed)"), va="center", fontsize=7)
    ax.set_yticks(range(len(rows)), [r["case"] for r in reversed(rows)], fontsize=8)
    ax.set_xlabel("robot time [s]")
    ax.set_title("Safety monitor per fault case (hatched: the fault's window)")
    ax.legend(handles=[*(Patch(color=c, label=s) for s, c in COLOURS.items() if s != "off"),
                       Patch(fill=False, hatch="///", label="fault")], loc="lower right", fontsize=7)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(out: Path, rows: Sequence[Mapping[str, Any]], cases: Sequence[FaultCase], command: str,
          threshold_n: float) -> None:
    """faults.json, faults.md and timeline.png in ``out``, each written whole (a temporary file, renamed)."""
    out.mkdir(parents=True, exist_ok=True)
    order = {c.name: k for k, c in enumerate(cases)}
    rows = sorted(rows, key=lambda r: order.get(r["case"], len(order)))
    data = {"command": command, "cases": [case_dict(c) for c in cases], "results": list(rows)}
    _atomic(out / "faults.json", json.dumps(data, indent=1))
    _atomic(out / "faults.md", markdown(rows, command, threshold_n))
    tmp = out / ".timeline.tmp.png"
    timeline_figure(rows, tmp)
    os.replace(tmp, out / "timeline.png")


def _atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
