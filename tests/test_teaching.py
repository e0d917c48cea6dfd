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
