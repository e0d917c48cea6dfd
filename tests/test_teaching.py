"""Teaching (paper IV-C) works at HEAD and reproduces the shipped task file.

The shipped ``wok.toml`` was taught on robot seed 424 (its ``taught`` line says
so), a draw no evaluation uses. Teaching finds the wok by the gaze search.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dualservo.experiments.scenarios import SCENARIOS
from dualservo.experiments.teaching import teach_scenario
from dualservo.robot import load_profile
from dualservo.settings import load_settings
from dualservo.tasks.poses import load_task


def test_re_teaching_the_wok_reproduces_the_shipped_file(tmp_path: object) -> None:
    from pathlib import Path

    shipped = load_task("wok", "armar3")
    seed = int(re.search(r"robot seed (\d+)", shipped.taught).group(1))  # type: ignore[union-attr]
    scenario = SCENARIOS["wok"]
    settings = load_settings(overrides={**scenario.teaching_scene(load_profile("armar3")), "seed": seed})
    taught, _, report = teach_scenario(scenario, settings, Path(str(tmp_path)) / "wok.toml")
    print("\n" + report)
    for side in ("left", "right"):
        for stage in ("pre", "grasp"):
            a = getattr(taught.hand(side), stage).matrix
            b = getattr(shipped.hand(side), stage).matrix
            assert np.linalg.norm(a[:3, 3] - b[:3, 3]) <= 1e-3, (side, stage)
            assert np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()) <= 0.5, (side, stage)
    assert np.allclose(taught.approach, shipped.approach, atol=1e-3)


@pytest.mark.slow
def test_a_trial_teaches_on_its_own_robot_in_the_teaching_layout(tmp_path: object) -> None:
    """`evaluate --teach` (the paper's protocol): the poses are taught on the trial's robot, with the wok where
    the scenario teaches it even when the settings file draws it anywhere along the counter."""
    from pathlib import Path

    from dualservo.evaluation.spec import TrialSpec
    from dualservo.evaluation.trial import teach_robot
    from dualservo.experiments.runner import pose_distance_mm_deg

    folder = Path(str(tmp_path))
    anywhere = folder / "anywhere.toml"
    # a scene that the teaching layout must not inherit (the wok at the counter's far end would fail its check)
    anywhere.write_text("[scene.objects.wok]\nposition = [0.80, 0.35]\nposition_jitter = [0.20, 0.40]\n")
    seed = 307
    taught = load_task(str(teach_robot("wok", seed, "default", folder, str(anywhere))), "armar3")
    shipped = load_task("wok", "armar3")
    assert f"robot seed {seed}," in taught.taught
    assert np.allclose(taught.approach, shipped.approach, atol=0.02)  # the teaching layout, not the file's
    scenario = SCENARIOS["wok"]
    _, design = scenario.teaching_design(load_settings().controller, load_profile("armar3"))
    for side in ("left", "right"):
        for k, stage in enumerate(("pre", "grasp")):
            measured = getattr(taught.hand(side), stage).matrix
            position, rotation = pose_distance_mm_deg(measured, design[side][k])
            assert position <= 15.0 and rotation <= 6.0, (side, stage, position, rotation)  # this robot's view
        assert not np.allclose(taught.hand(side).grasp.matrix, shipped.hand(side).grasp.matrix, atol=1e-4)
    spec = TrialSpec("wok", seed, teach=True)
    assert "--teach" in spec.command() and TrialSpec.from_dict(spec.to_dict()) == spec


def test_a_taught_trial_teaches_with_its_calibration_and_grasps_with_what_it_taught(monkeypatch: pytest.MonkeyPatch,
                                                                                   ) -> None:
    """The wiring of `evaluate --teach --calibrate [--calibrate-arms]`: calibrate (the head, then the arms through
    it), then teach with that calibration, then run the taught file (the simulation itself replaced by
    recorders)."""
    from pathlib import Path

    import dualservo.experiments.runner as runner
    from dualservo.evaluation import trial
    from dualservo.evaluation.spec import TrialSpec

    calls: dict[str, object] = {}

    def calibrate(seed: int, gap: str, folder: Path, settings_file: str | None = None,
                  robot: str | None = None) -> Path:
        return folder / f"head{seed}.toml"

    def calibrate_arms(seed: int, gap: str, folder: Path, settings_file: str | None = None,
                       calibration: Path | None = None, robot: str | None = None) -> Path:
        calls["arms"] = calibration
        return folder / f"arms{seed}.toml"

    def teach(scenario: str, seed: int, gap: str, folder: Path, settings_file: str | None = None,
              calibration: Path | None = None, mode: str = "servo", robot: str | None = None,
              arm_calibration: Path | None = None, truth_out: dict | None = None) -> Path:
        calls["teach"] = (scenario, seed, gap, calibration, mode)
        calls["teach_arms"] = arm_calibration
        return folder / f"taught{seed}.toml"

    def prepare(scenario: object, settings: object, mode: str = "servo", task_file: str | None = None) -> None:
        calls["prepare"] = (settings.perception.calibration, task_file)  # type: ignore[attr-defined]
        calls["prepare_arms"] = settings.arm_calibration  # type: ignore[attr-defined]
        raise RuntimeError("recorded")

    monkeypatch.setattr(trial, "calibrate_robot", calibrate)
    monkeypatch.setattr(trial, "calibrate_arms_robot", calibrate_arms)
    monkeypatch.setattr(trial, "teach_robot", teach)
    monkeypatch.setattr(runner, "prepare", prepare)
    result = trial.run_trial(TrialSpec("wok", 11, gap="large", calibrate=True, teach=True))
    assert "recorded" in result["metrics"]["failure"]
    scenario, seed, gap, calibration, mode = calls["teach"]  # type: ignore[misc]
    assert (scenario, seed, gap, mode) == ("wok", 11, "large", "servo") and Path(calibration).name == "head11.toml"
    head, task_file = calls["prepare"]  # type: ignore[misc]
    assert Path(head).name == "head11.toml" and Path(task_file).name == "taught11.toml"
    assert calls["teach_arms"] is None and calls["prepare_arms"] == ""  # no --calibrate-arms: the description's
    result = trial.run_trial(TrialSpec("wok", 12))
    assert calls["prepare"][1] is None  # type: ignore[index]  # untaught: the shipped file
    # --calibrate-arms: the arms calibrated through the calibrated head, then taught and run with both
    trial.run_trial(TrialSpec("wok", 13, calibrate=True, teach=True, calibrate_arms=True))
    assert Path(calls["arms"]).name == "head13.toml"  # type: ignore[arg-type]
    assert Path(calls["teach_arms"]).name == "arms13.toml"  # type: ignore[arg-type]
    assert Path(calls["prepare_arms"]).name == "arms13.toml"  # type: ignore[arg-type]


def test_an_evaluation_stored_before_teaching_existed_is_the_same_evaluation(tmp_path: object) -> None:
    from pathlib import Path

    from dualservo.errors import DualservoError
    from dualservo.evaluation.store import MANIFEST, ResultStore, identity

    old = {"scenario": "wok", "gap": "default", "calibrate": False, "time_limit_s": None, "settings_file": None,
           "settings_sha256": None}
    assert identity("wok", "default", False, None, None) == old
    folder = Path(str(tmp_path))
    (folder / MANIFEST).write_text(json.dumps({"evaluation": old}))  # as an evaluation of last round wrote it
    ResultStore(folder, identity("wok", "default", False, None, None, teach=False), resume=True)
    with pytest.raises(DualservoError, match="teach None there, True now"):
        ResultStore(folder, identity("wok", "default", False, None, None, teach=True), resume=True)


@pytest.mark.slow
def test_teaching_the_pour_measures_how_each_object_sits_in_the_closed_hand(monkeypatch: pytest.MonkeyPatch,
                                                                            tmp_path: object) -> None:
    """Closing the fingers moves an object in the hand; the pour carries the objects by the relation taught with
    the fingers closed. Against the simulator's truth at that moment it is closer than the open-hand grasp pose,
    and re-teaching reproduces the shipped file."""
    import contextlib
    from collections.abc import Iterator
    from pathlib import Path

    from dualservo.experiments.runner import pose_distance_mm_deg
    from dualservo.sim.guide import TeachingGuide

    truth: dict[str, np.ndarray] = {}
    steady = TeachingGuide.steady

    @contextlib.contextmanager
    def watched(guide: TeachingGuide, names: tuple[str, ...]) -> Iterator[None]:
        for side, name in (("left", "cup"), ("right", "carton")):  # the hands closed on their objects, measured
            truth[side] = np.linalg.solve(guide.truth.T_kitchen_object(name), guide.truth.T_kitchen_tcp(side))
        with steady(guide, names):
            yield

    monkeypatch.setattr(TeachingGuide, "steady", watched)
    shipped = load_task("pour", "armar3")
    seed = int(re.search(r"robot seed (\d+)", shipped.taught).group(1))  # type: ignore[union-attr]
    scenario = SCENARIOS["pour"]
    layout = scenario.teaching_scene(load_profile("armar3"))
    settings = load_settings(overrides={"seed": seed}, defaults=layout)  # as `dualservo teach`
    taught, _, report = teach_scenario(scenario, settings, Path(str(tmp_path)) / "pour.toml")
    print("\n" + report)
    moved = {}
    for side in ("left", "right"):
        held, grasp = taught.hand(side).held, taught.hand(side).grasp
        assert held is not None
        position, rotation = pose_distance_mm_deg(held.matrix, truth[side])
        open_hand, _ = pose_distance_mm_deg(grasp.matrix, truth[side])
        moved[side] = open_hand
        assert position <= 8.0 and rotation <= 5.0, (side, position, rotation)  # the eyes' and the model's errors
        assert position < open_hand, (side, position, open_hand)
        again = shipped.hand(side).held
        assert again is not None and np.allclose(held.matrix[:3, 3], again.matrix[:3, 3], atol=1e-3), side
    assert moved["right"] >= 10.0, moved  # the carton truly moves in the hand: the taught relation matters
