"""`dualservo evaluate`: intervals, atomic per-trial files, resume after a kill, executors that agree, bad input.

Trials here are shortened (``--time-limit``): what is checked is the machinery,
which treats a 2 s trial exactly as a 60 s one. Seeds 300-309 are used nowhere else.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dualservo.errors import DualservoError
from dualservo.evaluation.evaluate import EvaluationPlan, evaluate
from dualservo.evaluation.executors import PoolExecutor, RayExecutor, SerialExecutor
from dualservo.evaluation.spec import TrialSpec
from dualservo.evaluation.store import ResultStore, identity
from dualservo.evaluation.summary import summarize, wilson_interval
from dualservo.evaluation.trial import run_trial
from dualservo.experiments.runner import TIMING_KEYS

DUALSERVO = [sys.executable, "-m", "dualservo.cli"]
SHORT = 1.5  # [s] of robot time per trial


def _wilson_by_hand(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval from its textbook formula (the oracle for scipy's)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


@pytest.mark.parametrize(("k", "n"), [(0, 2), (10, 10), (7, 25), (193, 200), (1, 1)])
def test_the_wilson_interval_is_the_textbook_one(k: int, n: int) -> None:
    low, high = wilson_interval(k, n)
    expected = _wilson_by_hand(k, n)
    assert abs(low - max(expected[0], 0.0)) < 1e-9 and abs(high - min(expected[1], 1.0)) < 1e-9
    assert low <= k / n <= high


def _deterministic(result: dict[str, Any]) -> dict[str, Any]:
    """A trial result without what depends on the machine (wall-clock times)."""
    metrics = {k: v for k, v in result["metrics"].items() if k not in TIMING_KEYS}
    return {"spec": result["spec"], "metrics": metrics}


def _report_without_timing(folder: Path) -> dict[str, Any]:
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("throughput")
    summary.pop("command")
    return summary


def _trials(folder: Path) -> dict[str, dict[str, Any]]:
    return {p.name: _deterministic(json.loads(p.read_text())) for p in sorted((folder / "trials").glob("*.json"))}


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*DUALSERVO, *args], capture_output=True, text=True, timeout=300)


def test_a_trial_file_is_whole_or_absent_and_a_foreign_folder_is_refused(tmp_path: Path) -> None:
    evaluation = identity("wok", "default", False, SHORT, None)
    store = ResultStore(tmp_path / "ev", evaluation, resume=False)
    spec = TrialSpec("wok", 300, time_limit_s=SHORT)
    store.write({"spec": spec.to_dict(), "metrics": {"success": False}})
    assert store.done(spec) and store.load(spec)["metrics"] == {"success": False}
    assert [p.name for p in (tmp_path / "ev" / "trials").iterdir()] == [f"{spec.key}.json"]  # no temporary left
    with pytest.raises(DualservoError, match="another evaluation"):
        ResultStore(tmp_path / "ev", identity("wok", "large", False, SHORT, None), resume=True)
    with pytest.raises(DualservoError, match="--resume"):
        ResultStore(tmp_path / "ev", evaluation, resume=False)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(DualservoError, match="not empty"):
        ResultStore(tmp_path / "other", evaluation, resume=False)
    ResultStore(tmp_path / "ev", evaluation, resume=True)  # the same evaluation goes on
    assert store.load(spec)["metrics"] == {"success": False}


@pytest.mark.slow
def test_a_killed_evaluation_resumed_gives_the_same_report(tmp_path: Path) -> None:
    args = ["evaluate", "wok", "--trials", "3", "--first-seed", "300", "--time-limit", str(SHORT), "--workers", "1"]
    whole = _cli(*args, "--out", str(tmp_path / "whole"))
    assert whole.returncode == 0, whole.stderr
    killed = tmp_path / "killed"
    process = subprocess.Popen([*DUALSERVO, *args, "--out", str(killed)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(list((killed / "trials").glob("*.json"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    done = len(list((killed / "trials").glob("*.json")))
    assert 2 <= done < 6, "the kill should fall between the first trials and the last"
    refused = _cli(*args, "--out", str(killed))
    assert refused.returncode == 2 and "--resume" in refused.stderr  # not resumed by accident
    resumed = _cli(*args, "--out", str(killed), "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"ran {6 - done} trials, kept {done}" in resumed.stdout
    assert _trials(killed) == _trials(tmp_path / "whole")
    assert _report_without_timing(killed) == _report_without_timing(tmp_path / "whole")
    assert (killed / "report.md").exists()


@pytest.mark.slow
def test_serial_pool_and_ray_give_identical_trials() -> None:
    specs = [TrialSpec("wok", seed, mode, time_limit_s=2.5) for seed in (301, 302) for mode in ("servo",
                                                                                                   "kinematic-hands")]
    serial = sorted((_deterministic(r) for r in SerialExecutor().run(run_trial, specs)), key=json.dumps)
    pool = PoolExecutor(2)
    try:
        pooled = sorted((_deterministic(r) for r in pool.run(run_trial, specs)), key=json.dumps)
    finally:
        pool.close()
    ray = RayExecutor("local", workers=2)
    try:
        on_ray = sorted((_deterministic(r) for r in ray.run(run_trial, specs)), key=json.dumps)
    finally:
        ray.close()
    assert pooled == serial
    assert on_ray == serial
    assert len({json.dumps(r["metrics"], sort_keys=True) for r in serial}) == len(specs)  # the draws differ


def test_bad_input_is_one_line_and_loses_no_trial(tmp_path: Path) -> None:
    cases = [(["evaluate", "pancake", "--trials", "2", "--out", str(tmp_path / "a")], "unknown experiment"),
             (["evaluate", "wok", "--trials", "0", "--out", str(tmp_path / "b")], "--trials must be at least 1"),
             (["evaluate", "wok", "--trials", "1", "--ray", "127.0.0.1:1", "--time-limit", "1",
               "--out", str(tmp_path / "c")], "cannot reach the Ray cluster"),
             (["evaluate", "wok", "--trials", "1", "--workers", "0", "--out", str(tmp_path / "d")],
              "--workers must be at least 1"),
             (["evaluate", "wok", "--trials", "1", "--modes", "servo,pancake", "--out", str(tmp_path / "e")],
              "unknown mode"),
             (["evaluate", "wok", "--trials", "1", "--modes", ",", "--out", str(tmp_path / "f")], "no mode to run"),
             (["run", "wok", "--teach", "--task", "wok", "--out", str(tmp_path / "g")], "--teach and --task")]
    for args, message in cases:
        result = _cli(*args)
        assert result.returncode == 2, (args, result.stderr)
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], result.stderr
    # An evaluation folder with a finished trial: another evaluation pointed at it is refused, the trial stays.
    folder = tmp_path / "held"
    plan = EvaluationPlan("wok", 1, first_seed=303, time_limit_s=0.5, modes=("servo",))
    evaluate(plan, folder, progress=False)
    before = (folder / "trials" / "seed000303_servo.json").read_text()
    result = _cli("evaluate", "wok", "--trials", "1", "--first-seed", "303", "--gap", "large", "--time-limit", "0.5",
                  "--out", str(folder))
    assert result.returncode == 2 and "holds another evaluation" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert (folder / "trials" / "seed000303_servo.json").read_text() == before


def test_the_summary_counts_each_mode_on_the_same_draws() -> None:
    """Made-up results with a known answer."""

    def result(seed: int, mode: str, success: bool) -> dict[str, Any]:
        errors = {side: {"taught_mm": float(seed), "taught_deg": 1.0, "design_mm": 2.0, "design_deg": 1.0,
                         "fk_mm": 15.0, "fk_deg": 2.0} for side in ("left", "right")}
        return {"spec": TrialSpec("wok", seed, mode).to_dict(),
                "metrics": {"success": success, "failure": None if success else "timed out", "grasp_error": errors,
                            "phase_durations_s": {"grasp": 2.0}}}

    results = [result(s, "servo", s != 3) for s in range(1, 6)] + [result(s, "kinematic-hands", s in (1, 3))
                                                                    for s in range(1, 6)]
    summary = summarize(results)
    assert list(summary["modes"]) == ["servo", "kinematic-hands"]
    servo = summary["modes"]["servo"]
    assert (servo["successes"], servo["trials"]) == (4, 5)
    assert servo["grasp_error"]["left"]["taught_mm"]["median"] == 3.0
    assert [f["seed"] for f in servo["failures"]] == [3]
    assert "--seed 3" in servo["failures"][0]["command"]
    assert summary["paired"]["kinematic-hands"] == {"draws": 5, "both": 1, "only_servo": 3, "only_baseline": 1,
                                                    "neither": 0}


def test_a_part_of_an_evaluation_records_the_whole_evaluation_s_command() -> None:
    from dualservo.cli import _without_modes

    words = ["evaluate", "wok", "--trials", "200", "--modes", "servo", "--teach", "--modes=kinematic-hands", "--out",
             "DIR"]
    assert _without_modes(words) == ["evaluate", "wok", "--trials", "200", "--teach", "--out", "DIR"]


def test_the_grasp_error_s_breakdown_names_each_injected_error() -> None:
    """Poses made with known errors: the estimated hand-on-object 1 mm and 2 deg from the taught pose (servo),
    the true one 2 mm from the estimated (estimate), the object's track 3 mm off (object), the taught pose 1.5 mm
    from the true hand when taught (teaching), that 4 mm from the design (sag)."""
    from scipy.spatial.transform import Rotation

    from dualservo.experiments.runner import GraspSnapshot, grasp_breakdown, pose_distance_mm_deg

    def pose(rotvec_deg: tuple[float, float, float], p_mm: tuple[float, float, float]) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_rotvec(np.radians(rotvec_deg)).as_matrix()
        T[:3, 3] = np.array(p_mm) / 1e3
        return T

    taught = pose((5, -10, 80), (20, 140, 30))
    estimated_rel = taught @ pose((2, 0, 0), (0, 0, 0)) @ pose((0, 0, 0), (1, 0, 0))
    true_rel = estimated_rel.copy()
    true_rel[:3, 3] += [0.0, 0.002, 0.0]
    K_platform, P_object = pose((0, 0, 40), (900, -300, 0)), pose((0, 0, -15), (650, 20, 920))
    P_object_estimated = P_object @ pose((0, 0, 0), (0, 0, 3))
    shot = GraspSnapshot(K_platform @ P_object @ true_rel, K_platform @ P_object, P_object @ true_rel,
                         np.eye(4), P_object, P_object_estimated @ estimated_rel, P_object_estimated)
    teaching = taught @ pose((0, 0, 0), (0, 1.5, 0))
    design = teaching @ pose((0, 0, 0), (0, 0, -4))
    rows = grasp_breakdown(shot, taught, teaching, design)
    expected = {"servo": (1.0, 2.0), "estimate": (2.0, 0.0), "object": (3.0, 0.0), "teaching": (1.5, 0.0),
                "sag": (4.0, 0.0)}
    # the true grasp against the true taught hand: from the poses' own translations and rotations
    offset = np.linalg.solve(teaching, true_rel)
    expected["demonstrated"] = (np.linalg.norm(true_rel[:3, 3] - teaching[:3, 3]) * 1e3,
                                np.degrees(Rotation.from_matrix(offset[:3, :3]).magnitude()))
    for name, (mm, deg) in expected.items():
        assert rows[name] == pytest.approx((mm, deg), abs=1e-6), name
    hand = np.linalg.norm((P_object_estimated @ estimated_rel)[:3, 3] - (P_object @ true_rel)[:3, 3]) * 1e3
    assert rows["hand"][0] == pytest.approx(hand, abs=1e-9)
    total = pose_distance_mm_deg(true_rel, taught)[0]
    assert total <= rows["servo"][0] + rows["estimate"][0] + 1e-9
    unseen = GraspSnapshot(shot.T_kitchen_tcp, shot.T_kitchen_object, shot.T_platform_tcp_true, np.eye(4))
    assert grasp_breakdown(unseen, taught) == {}  # no estimates and not taught in the trial: nothing to say
