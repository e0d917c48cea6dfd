"""Teaching (paper IV-C) works at HEAD and reproduces the shipped task file.

The shipped ``wok.toml`` was taught on robot seed 424 (its ``taught`` line says
so), a draw no evaluation uses. Teaching finds the wok by the gaze search.
"""

from __future__ import annotations

import re

import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.experiments.scenarios import SCENARIOS
from dualservo.experiments.teaching import teach_scenario
from dualservo.settings import load_settings
from dualservo.tasks.poses import load_task


def test_re_teaching_the_wok_reproduces_the_shipped_file(tmp_path: object) -> None:
    from pathlib import Path

    shipped = load_task("wok")
    seed = int(re.search(r"robot seed (\d+)", shipped.taught).group(1))  # type: ignore[union-attr]
    scenario = SCENARIOS["wok"]
    settings = load_settings(overrides={**scenario.teaching_scene(), "seed": seed})
    taught, _, report = teach_scenario(scenario, settings, Path(str(tmp_path)) / "wok.toml")
    print("\n" + report)
    for side in ("left", "right"):
        for stage in ("pre", "grasp"):
            a = getattr(taught.hand(side), stage).matrix
            b = getattr(shipped.hand(side), stage).matrix
            assert np.linalg.norm(a[:3, 3] - b[:3, 3]) <= 1e-3, (side, stage)
            assert np.degrees(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()) <= 0.5, (side, stage)
    assert np.allclose(taught.approach, shipped.approach, atol=1e-3)


def test_a_trial_teaches_on_its_own_robot_in_the_teaching_layout(tmp_path: object) -> None:
    """`evaluate --teach` (the paper's protocol): the poses are taught on the trial's robot, with the wok where
    the scenario teaches it even when the settings file draws it anywhere along the counter."""
    from pathlib import Path

    from dualservo.evaluation.spec import TrialSpec
    from dualservo.evaluation.trial import teach_robot
    from dualservo.experiments.runner import pose_distance_mm_deg

    folder = Path(str(tmp_path))
    anywhere = folder / "anywhere.toml"
    anywhere.write_text("[scene.objects.wok]\nposition = [0.58, 0.35]\nposition_jitter = [0.02, 0.40]\n")
    seed = 307
    taught = load_task(str(teach_robot("wok", seed, "default", folder, str(anywhere))))
    shipped = load_task("wok")
    assert f"robot seed {seed}," in taught.taught
    assert np.allclose(taught.approach, shipped.approach, atol=0.02)  # the teaching layout, not the file's
    scenario = SCENARIOS["wok"]
    _, design = scenario.teaching_design(load_settings().controller)
    for side in ("left", "right"):
        for k, stage in enumerate(("pre", "grasp")):
            measured = getattr(taught.hand(side), stage).matrix
            position, rotation = pose_distance_mm_deg(measured, design[side][k])
            assert position <= 15.0 and rotation <= 6.0, (side, stage, position, rotation)  # this robot's view
        assert not np.allclose(taught.hand(side).grasp.matrix, shipped.hand(side).grasp.matrix, atol=1e-4)
    spec = TrialSpec("wok", seed, teach=True)
    assert "--teach" in spec.command() and TrialSpec.from_dict(spec.to_dict()) == spec
