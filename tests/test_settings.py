"""Settings are typed and validated: a bad file gives one line that names the field."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dualservo.errors import SettingsError
from dualservo.settings import load_settings

BAD_FILES = {
    'seed = "three"\n': "seed: expected an integer",
    "[sim]\nphysics_rate_hz = 333\n": "sim.physics_rate_hz: must be a whole multiple",
    "[sim]\ncamera_rate = 30\n": "sim.camera_rate: unknown field; valid fields:",
    '[sim.gap]\npreset = "huge"\n': "sim.gap.preset: expected one of 'off', 'default', 'large', 'imperfect-eyes'",
    "[scene.objects.pan]\nposition = [0.6, 0.0]\n": "scene.objects.pan: unknown object; valid choices: wok, cup",
    "[scene.objects.wok]\nposition = [0.6]\n": "scene.objects.wok.position: expected a list of 2 values",
    "[scene.objects.cup]\nyaw_deg = 3\n": "scene.objects.cup.position: missing required field",
    "[objects.cup]\nradius = -0.04\n": "objects.cup: cup dimensions and mass must be positive",
    "seed = [1\n": "not valid TOML",
    "[control.force]\nsafety_threshold = inf\n": "control.force.safety_threshold: expected a finite number, got inf",
    "[control.force]\nsafety_threshold = nan\n": "control.force.safety_threshold: expected a finite number, got nan",
    "[control.force]\nsafety_threshold = 0\n": "control.force: safety_threshold must be positive",
    "[scene.objects.wok]\nposition = [nan, 0.0]\n": "scene.objects.wok.position[0]: expected a finite number",
    "[safety]\nframe_timeout_s = -1\n": "safety.frame_timeout_s: must be a positive finite number",
    '[[sim.faults]]\nkind = "drop"\nstart_s = 1\n': "sim.faults[0].kind: unknown fault kind 'drop'; valid choices:",
    '[perception]\nhand_orientation = "magic"\n':
        "perception: hand_orientation must be 'robot', 'kinematics' or 'vision', got 'magic'",
    "[estimation]\npose_fit_rms = 0\n": "estimation: pose_fit_rms must be positive",
}


@pytest.mark.parametrize(("text", "message"), list(BAD_FILES.items()))
def test_a_bad_file_names_the_field(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SettingsError) as error:
        load_settings(path)
    assert message in str(error.value)
    assert str(error.value).startswith(str(path))
    assert "\n" not in str(error.value)


def test_a_missing_file_is_one_clear_line(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match="no such settings file"):
        load_settings(tmp_path / "absent.toml")


def test_a_good_file_overrides_only_what_it_names(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text('seed = 4\n[sim.gap]\npreset = "large"\n[scene.objects.wok]\nposition = [0.65, 0.02]\n')
    settings = load_settings(path, overrides={"sim.camera_rate_hz": 15.0})
    assert settings.seed == 4
    assert settings.sim.gap.preset == "large"
    assert settings.sim.camera_rate_hz == 15.0
    assert settings.sim.physics_rate_hz == 500.0
    assert settings.scene.objects["wok"].position == (0.65, 0.02)
    assert set(settings.scene.objects) == {"wok"}  # a file that lists objects lists all of them


def test_the_command_line_prints_one_line_and_exits_2(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("[sim]\ncontrol_rate_hz = 0\n")
    result = subprocess.run([sys.executable, "-m", "dualservo.cli", "scene", "--out", str(tmp_path / "out"),
                             "--settings", str(path)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "sim: rates must be positive" in lines[0]


@pytest.mark.parametrize(("words", "message"), [
    (["run", "wok", "--task", "absent.toml"], "absent.toml: no such task file"),
    (["run", "kettle"], "unknown experiment 'kettle'; valid choices: pour, wok"),
    (["faults", "--only", "meteor"], "unknown fault case 'meteor'; valid choices:"),
])
def test_a_bad_command_line_is_one_line_and_writes_nothing(tmp_path: Path, words: list[str], message: str) -> None:
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "dualservo.cli", *words, "--out", str(out)],
                            capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [f"error: {message}"] or message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not out.exists()


@pytest.mark.parametrize("command", [["run", "wok"], ["evaluate", "wok", "--trials", "1"]])
def test_a_fault_after_the_run_s_end_is_named_before_the_run(tmp_path: Path, command: list[str]) -> None:
    path = tmp_path / "late.toml"
    path.write_text('[[sim.faults]]\nkind = "drop_frames"\nstart_s = 8.0\nduration_s = 1.0\n')
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "dualservo.cli", *command, "--settings", str(path),
                             "--time-limit", "5", "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert "sim.faults[0].start_s: 8 s is after the run's end (5 s)" in result.stderr
    assert not out.exists()


def test_the_orientation_from_vision_on_a_robot_without_pose_markers_is_one_clear_error() -> None:
    import dataclasses

    from dualservo.model import NominalModel
    from dualservo.objects import ObjectCatalog
    from dualservo.perception import Perception
    from dualservo.perception.settings import PerceptionSettings
    from dualservo.robot import load_profile

    profile = load_profile("armar3")
    bare = dataclasses.replace(profile, arms={side: dataclasses.replace(arm, pose_marker_frames=())
                                              for side, arm in profile.arms.items()})
    nominal = NominalModel(bare)
    Perception(nominal, PerceptionSettings(), ObjectCatalog())  # the paper's way needs no pose markers
    with pytest.raises(SettingsError, match="needs every arm's pose_marker_frames"):
        Perception(nominal, PerceptionSettings(hand_orientation="vision"), ObjectCatalog())


def test_an_arm_profile_with_a_hand_posture_of_the_wrong_size_is_refused() -> None:
    import dataclasses

    from dualservo.robot import load_profile

    arm = load_profile("armar3").arms["left"]
    with pytest.raises(ValueError, match="one value per hand joint"):
        dataclasses.replace(arm, hand_open_deg=arm.hand_open_deg[:-1])
    with pytest.raises(ValueError, match="at least two frames"):
        dataclasses.replace(arm, pose_marker_frames=arm.pose_marker_frames[:1])
