"""State estimation: hand offsets (eq. 1-2), marker allocation (IV-B), object tracks (II-B)."""

from dualservo.estimation.allocation import Allocation, allocate
from dualservo.estimation.estimator import Estimate, StateEstimator, VisualUpdate
from dualservo.estimation.hand import HandEstimate, HandEstimator
from dualservo.estimation.modes import VISION_MODES, VisionMode, vision_mode
from dualservo.estimation.objects import ObjectEstimate, ObjectTracker
from dualservo.estimation.readings import ReadingHistory
from dualservo.estimation.settings import EstimationSettings

__all__ = [
    "Allocation",
    "Estimate",
    "EstimationSettings",
    "HandEstimate",
    "HandEstimator",
    "ObjectEstimate",
    "ObjectTracker",
    "ReadingHistory",
    "StateEstimator",
    "VISION_MODES",
    "VisionMode",
    "VisualUpdate",
    "allocate",
    "vision_mode",
]
