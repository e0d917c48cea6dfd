"""The paper's figures for a run: platform servoing distances (Fig. 7), TCP distances with the visual
update phases marked (Fig. 8), and the x, y, z distances of the left hand (Fig. 9); for the pour, the juice
over time with the carried objects' distances."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dualservo.experiments.runner import Run  # noqa: E402
from dualservo.robot.profile import SIDES  # noqa: E402

COLOURS = {"left": "tab:green", "right": "tab:blue"}


def _phase_marks(ax: plt.Axes, time: np.ndarray, phases: list[str]) -> None:
    """Thin vertical lines where the task changes phase, labelled at the top (only those in the axes' time span)."""
    low, high = ax.get_xlim()
    for k in range(1, len(phases)):
        if phases[k] != phases[k - 1] and low <= time[k] <= high:
            ax.axvline(time[k], color="0.7", lw=0.8, ls=":")
            ax.text(time[k], 1.0, f" {phases[k]}", transform=ax.get_xaxis_transform(), fontsize=7, color="0.4",
                    va="top", rotation=90)


def plot_platform(run: Run, path: Path) -> Path | None:
    """Fig. 7: how far the platform still had to go while it servoed towards the counter."""
    trace = run.trace
    rows = [(t, d) for t, d in zip(trace.time, trace.platform_distance, strict=True) if d is not None]
    if not rows:
        return None
    t = np.array([r[0] for r in rows])
    d = np.array([r[1] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 3.6))
    ax.plot(t, d[:, 0] * 1e3, label="x (towards the counter)")
    ax.plot(t, d[:, 1] * 1e3, label="y (along it)")
    ax.plot(t, np.hypot(d[:, 0], d[:, 1]) * 1e3, "k", lw=1.6, label="distance")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("remaining [mm]")
    ax2 = ax.twinx()
    ax2.plot(t, np.degrees(d[:, 2]), color="tab:red", ls="--", label="yaw")
    ax2.set_ylabel("yaw remaining [deg]", color="tab:red")
    ax.set_title("Platform servoing to the wok (cf. paper Fig. 7)")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _finish(fig: plt.Figure, ax: plt.Axes, t: np.ndarray, phases: list[str], window: np.ndarray, ylabel: str,
            title: str, path: Path) -> Path:
    """Phase marks, the servoing time window, labels; then save and close."""
    if window.any():
        ax.set_xlim(t[window][0] - 0.5, t[window][-1] + 0.5)
    _phase_marks(ax, t, phases)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


_SERVOING = ("approach", "grasp", "retreat", "relook", "reposition", "close")


def _servo_window(run: Run) -> np.ndarray:
    return np.array([p in _SERVOING and bool(run.trace.stage["left"][k]) for k, p in enumerate(run.trace.phase)])


def plot_tcp_distances(run: Run, path: Path) -> Path:
    """Fig. 8: target-to-TCP distance of both hands, estimated (solid) and true (dotted), with visual fixes."""
    trace = run.trace
    t = np.array(trace.time)
    window = _servo_window(run)
    fig, ax = plt.subplots(figsize=(8, 4))
    top = 0.0
    for side in SIDES:
        estimated = np.array(trace.estimated_error[side]) * 1e3
        true = np.array(trace.true_error[side]) * 1e3
        estimated[~window], true[~window] = np.nan, np.nan
        ax.plot(t, estimated, color=COLOURS[side], label=f"{side} hand (estimate)")
        ax.plot(t, true, color=COLOURS[side], ls=":", label=f"{side} hand (true)")
        top = max(top, float(np.nanmax(np.r_[estimated, true, 1.0])))
    for k, side in enumerate(SIDES):  # visual update phases as bars under the curves (paper: green and blue)
        fixed = np.array(trace.fixed[side]) & window
        y = -top * (0.04 + 0.05 * k)
        ax.scatter(t[fixed], np.full(fixed.sum(), y), marker="|", s=60, color=COLOURS[side], lw=1)
    ax.set_ylim(-top * 0.15, top * 1.05)
    return _finish(fig, ax, t, trace.phase, window, "distance to target [mm]",
                   "TCP distances to the pre- and grasp poses; bars: visual updates (cf. paper Fig. 8)", path)


def plot_left_hand(run: Run, path: Path) -> Path:
    """Fig. 9: x, y and z of the target-to-TCP distance of the left hand."""
    trace = run.trace
    t = np.array(trace.time)
    window = _servo_window(run)
    vectors = np.array(trace.error_vector["left"]) * 1e3
    vectors[~window] = np.nan
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for k, axis in enumerate("xyz"):
        ax.plot(t, vectors[:, k], label=axis)
    return _finish(fig, ax, t, trace.phase, window, "target - TCP [mm]",
                   "Left hand: x, y, z distances to its target, world axes (cf. paper Fig. 9)", path)


_MANIPULATING = ("raise", "bring", "tip", "tilt", "pour", "untilt", "back", "hold")


def plot_pour(run: Run, path: Path) -> Path | None:
    """The pour: where the juice is over time, the carton's and the cup's tilt, and how far each carried object
    is from its target (estimated through its hand, eq. 6), with the hands' visual fixes as bars."""
    trace = run.trace
    if not trace.juice or "carton" not in trace.object_tilt:
        return None
    t = np.array(trace.time)
    window = np.array([p in _MANIPULATING for p in trace.phase])
    if not window.any():
        return None
    juice = np.array(trace.juice, dtype=float)  # in carton, in cup, spilled, in flight
    fig, (top, middle, bottom) = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True,
                                              gridspec_kw={"height_ratios": [1.2, 0.8, 1.0]})
    for column, label, colour in ((0, "in the carton", "tab:orange"), (1, "in the cup", "tab:blue"),
                                  (2, "spilled", "tab:red"), (3, "on its way", "0.5")):
        top.plot(t, juice[:, column], color=colour, label=label)
    top.set_ylabel("juice [particles]")
    top.set_title("The pour: juice, tilts, and the carried objects' distances to their targets")
    for name, colour in (("carton", "tab:orange"), ("cup", "tab:blue")):
        if name in trace.object_tilt:
            middle.plot(t, np.degrees(trace.object_tilt[name]), color=colour, label=f"{name} (true)")
    middle.set_ylabel("tilt [deg]")
    top_mm = 1.0
    for side in SIDES:
        estimated = np.array(trace.estimated_error[side]) * 1e3
        estimated[~window] = np.nan
        bottom.plot(t, estimated, color=COLOURS[side], label=f"{side} hand's object (estimate)")
        top_mm = max(top_mm, float(np.nanmax(np.r_[estimated, 1.0])))
    for k, side in enumerate(SIDES):
        fixed = np.array(trace.fixed[side]) & window
        bottom.scatter(t[fixed], np.full(fixed.sum(), -top_mm * (0.04 + 0.05 * k)), marker="|", s=60,
                       color=COLOURS[side], lw=1)
    bottom.set_ylim(-top_mm * 0.15, top_mm * 1.05)
    bottom.set_ylabel("distance to target [mm]")
    bottom.set_xlim(t[window][0] - 0.5, t[window][-1] + 0.5)
    for ax, where in ((top, "center left"), (middle, "upper left"), (bottom, "upper right")):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc=where)
    _phase_marks(top, t, trace.phase)
    bottom.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
