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
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from dualservo import config
from dualservo.controller_settings import ControllerSettings
from dualservo.sim.settings import SceneSettings, SimSettings


@dataclass(frozen=True, slots=True)
class Settings(ControllerSettings):
    """The controller's settings plus the seed, the simulator's and the scene's (flat, as in the TOML file)."""

    seed: int = 0
    sim: SimSettings = field(default_factory=SimSettings)
    scene: SceneSettings = field(default_factory=SceneSettings)

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError("seed must not be negative")

    @property
    def controller(self) -> ControllerSettings:
        """The part the controller is built from, as a plain ControllerSettings: no seed, simulator or scene."""
        return ControllerSettings(**{f.name: getattr(self, f.name) for f in fields(ControllerSettings)})


def load_settings(path: Path | str | None = None, overrides: Mapping[str, Any] | None = None,
                  defaults: Mapping[str, Any] | None = None) -> Settings:
    """The built-in defaults, then ``defaults`` (a scenario's scene, dotted keys), then the file at ``path``,
    then dotted-key ``overrides`` (e.g. ``{"sim.gap.preset": "off"}``, from the command line)."""
    data: dict[str, Any] = config.merge({}, defaults) if defaults else {}
    if path is not None:
        data = config.merge(data, config.load_toml(Path(path)))
    if overrides:
        data = config.merge(data, overrides)
    return config.build(Settings, data, source=str(path) if path is not None else "settings")
