"""What one trial is: a scenario, a seed (a robot draw, an object placement, a start pose) and a vision mode.

A trial is a pure function of its :class:`TrialSpec`: run alone, in a process
pool or on Ray, with or without video, the same spec gives the same metrics
(all but the wall-clock ones, ``runner.TIMING_KEYS``). The spec also knows the
one command that replays it.
"""

from __future__ import annotations

import shlex
from dataclasses import asdict, dataclass
from typing import Any

from dualservo.sim.settings import GAP_PRESETS as GAPS


@dataclass(frozen=True, slots=True)
class TrialSpec:
    scenario: str
    seed: int
    mode: str = "servo"  # an estimation.VISION_MODES name
    gap: str = "default"
    calibrate: bool = False  # calibrate this robot's head first (II-C), as `calibrate head` does
    settings_file: str | None = None  # a settings TOML applied under the scenario's own scene
    time_limit_s: float | None = None  # stop earlier than the scenario's timeout (tests, smoke runs) [s]
    teach: bool = False  # teach the poses on this robot first (IV-C), as `teach` does; else the shipped file
    robot: str | None = None  # a robot name or profile path; None: the settings' (ARMAR-III by default)
    calibrate_arms: bool = False  # calibrate this robot's arms first, as `calibrate arms` does

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ValueError("seed must not be negative")
        if self.gap not in GAPS:
            raise ValueError(f"gap must be one of {', '.join(GAPS)}")
        if self.time_limit_s is not None and self.time_limit_s <= 0:
            raise ValueError("time_limit_s must be positive")

    @property
    def key(self) -> str:
        """File stem of this trial's result: unique within one evaluation."""
        return f"seed{self.seed:06d}_{self.mode}"

    def command(self) -> str:
        """The command line that replays this trial exactly (add --record FILE.rrd to look inside)."""
        words = ["dualservo", "run", self.scenario, "--seed", str(self.seed), "--gap", self.gap]
        if self.robot is not None:
            words += ["--robot", self.robot]
        if self.mode != "servo":
            words += ["--mode", self.mode]
        if self.calibrate:
            words.append("--calibrate")
        if self.calibrate_arms:
            words.append("--calibrate-arms")
        if self.teach:
            words.append("--teach")
        if self.settings_file is not None:
            words += ["--settings", self.settings_file]
        if self.time_limit_s is not None:
            words += ["--time-limit", f"{self.time_limit_s:g}"]
        words += ["--out", f"out/replay/{self.key}"]
        return shlex.join(words)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrialSpec:
        return cls(**data)  # a spec stored before ``teach`` existed taught nothing: the default
