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
    '[sim.gap]\npreset = "huge"\n': "sim.gap.preset: expected one of 'off', 'default', 'large'",
    "[scene.objects.pan]\nposition = [0.6, 0.0]\n": "scene.objects.pan: unknown object; valid choices: wok, cup",
    "[scene.objects.wok]\nposition = [0.6]\n": "scene.objects.wok.position: expected a list of 2 values",
    "[scene.objects.cup]\nyaw_deg = 3\n": "scene.objects.cup.position: missing required field",
    "[objects.cup]\nradius = -0.04\n": "objects.cup: cup dimensions and mass must be positive",
    "seed = [1\n": "not valid TOML",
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
