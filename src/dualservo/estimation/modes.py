"""Which visual feedback the estimator uses: all of it (the paper), or a baseline that drops a part.

``kinematic-hands`` drops the hand markers (hands from forward kinematics
only, objects perceived and tracked as usual), ``objects-once`` also stops
perceiving each object once it has been located (the open loop the paper
argues against). ``servo-pose`` goes beyond the paper: the hands' orientation
from vision too (their pose markers, ``perception.hand_orientation = "vision"``),
so that both can be run on the same draws.
"""

from __future__ import annotations

from dataclasses import dataclass

from dualservo.errors import DualservoError, unknown_choice


@dataclass(frozen=True, slots=True)
class VisionMode:
    name: str
    hand_fixes: bool  # hand markers correct the hands' kinematic estimates (eq. 1-2)
    objects_tracked: bool  # objects are perceived all along, not only until first located
    summary: str
    hand_orientation: bool = False  # the hands' balls give their orientation too (whatever the settings say)


VISION_MODES: dict[str, VisionMode] = {mode.name: mode for mode in (
    VisionMode("servo", True, True, "visual servoing: hands and objects from vision (the paper; the hands' "
                                    "orientation as the robot's profile says)"),
    VisionMode("servo-pose", True, True, "visual servoing with the hands' orientation from vision too, their three "
                                         "balls fitted (beyond the paper)", hand_orientation=True),
    VisionMode("kinematic-hands", False, True, "hands from forward kinematics only, objects tracked by vision"),
    VisionMode("objects-once", False, False, "objects located once, then kinematics only (open loop)"),
)}


def vision_mode(name: str) -> VisionMode:
    if name not in VISION_MODES:
        raise DualservoError(unknown_choice("mode", name, VISION_MODES))
    return VISION_MODES[name]
