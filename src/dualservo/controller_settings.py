"""The controller's settings: what a robot's controller is built from, and nothing of the simulator.

The full :class:`dualservo.settings.Settings` adds the seed, the simulator and
the scene, which only the simulator and evaluation may see (ARCHITECTURE.md,
"Settings split at the boundary"); :attr:`Settings.controller` hands the
controller this part alone.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from dualservo.control.settings import ControlSettings
from dualservo.estimation.settings import EstimationSettings
from dualservo.gaze.settings import GazeSettings
from dualservo.objects import ObjectCatalog
from dualservo.perception.settings import PerceptionSettings
from dualservo.safety.settings import SafetySettings
from dualservo.tasks.settings import TaskSettings


@dataclass(frozen=True, slots=True)
class ControllerSettings:
    robot: str = "armar3"  # a robot folder under model/robots, or a profile.toml path
    arm_calibration: str = ""  # the arms' kinematic calibration file (`dualservo calibrate arms`); empty: none
    objects: ObjectCatalog = field(default_factory=ObjectCatalog)
    perception: PerceptionSettings = field(default_factory=PerceptionSettings)
    estimation: EstimationSettings = field(default_factory=EstimationSettings)
    gaze: GazeSettings = field(default_factory=GazeSettings)
    control: ControlSettings = field(default_factory=ControlSettings)
    tasks: TaskSettings = field(default_factory=TaskSettings)
    safety: SafetySettings = field(default_factory=SafetySettings)

    def with_hand_orientation(self) -> ControllerSettings:
        """These settings with the hands' orientation from vision (``perception.hand_orientation``)."""
        if self.perception.orientation_from_vision:
            return self
        return dataclasses.replace(self, perception=dataclasses.replace(self.perception, hand_orientation="vision"))
