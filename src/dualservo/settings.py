"""The settings of a dualservo run, loaded from TOML and validated.

The controller gets only :attr:`Settings.controller` (``controller_settings.py``);
the seed, ``sim`` and ``scene`` go to the simulator and to evaluation.

A settings file only needs the values it changes; everything else keeps the
defaults of the dataclasses. Example::

    seed = 3
    [sim.gap]
    preset = "large"
    [scene.objects.wok]
    position = [0.65, 0.02]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dualservo import config
from dualservo.control.settings import ControlSettings
from dualservo.controller_settings import ControllerSettings
from dualservo.estimation.settings import EstimationSettings
from dualservo.gaze.settings import GazeSettings
from dualservo.objects import ObjectCatalog
from dualservo.perception.settings import PerceptionSettings
from dualservo.sim.settings import SceneSettings, SimSettings
from dualservo.tasks.settings import TaskSettings


@dataclass(frozen=True, slots=True)
class Settings:
    seed: int = 0
    robot: str = "armar3"  # a robot folder under model/robots, or a profile.toml path
    objects: ObjectCatalog = field(default_factory=ObjectCatalog)
    perception: PerceptionSettings = field(default_factory=PerceptionSettings)
    estimation: EstimationSettings = field(default_factory=EstimationSettings)
    gaze: GazeSettings = field(default_factory=GazeSettings)
    control: ControlSettings = field(default_factory=ControlSettings)
    tasks: TaskSettings = field(default_factory=TaskSettings)
    sim: SimSettings = field(default_factory=SimSettings)
    scene: SceneSettings = field(default_factory=SceneSettings)

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError("seed must not be negative")

    @property
    def controller(self) -> ControllerSettings:
        """The part the controller is built from: no seed, no simulator, no scene."""
        return ControllerSettings(self.robot, self.objects, self.perception, self.estimation, self.gaze,
                                  self.control, self.tasks)


def load_settings(path: Path | str | None = None, overrides: Mapping[str, Any] | None = None) -> Settings:
    """Defaults, then the file at ``path``, then dotted-key ``overrides`` (e.g. ``{"sim.gap.preset": "off"}``)."""
    data: dict[str, Any] = config.load_toml(Path(path)) if path is not None else {}
    if overrides:
        data = config.merge(data, overrides)
    return config.build(Settings, data, source=str(path) if path is not None else "settings")
