"""Active gaze: fixation IK, velocity control, update gating, areas of interest, search (paper IV-A, IV-D1)."""

from dualservo.gaze.attention import AreaOfInterest, AttentionPlanner, fits_one_view
from dualservo.gaze.controller import HeadVelocityController
from dualservo.gaze.director import GazeDirector
from dualservo.gaze.gating import UpdateGate
from dualservo.gaze.ik import Fixation, FixationIK
from dualservo.gaze.search import GazeSearch, SearchStatus, search_points
from dualservo.gaze.settings import GazeSettings, SearchArea

__all__ = [
    "AreaOfInterest",
    "AttentionPlanner",
    "Fixation",
    "FixationIK",
    "GazeDirector",
    "GazeSearch",
    "GazeSettings",
    "HeadVelocityController",
    "SearchArea",
    "SearchStatus",
    "UpdateGate",
    "fits_one_view",
    "search_points",
]
