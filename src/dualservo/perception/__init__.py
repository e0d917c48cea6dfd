"""Perception with an active stereo head: cameras, markers, objects (paper II)."""

from dualservo.perception.camera import PinholeCamera, StereoPair, camera_from_state, stereo_from_state
from dualservo.perception.head_eye import HeadEyeCalibration, HeadEyeModel, load_head_eye
from dualservo.perception.health import StereoHealth
from dualservo.perception.markers import MarkerCandidate, MarkerDetector
from dualservo.perception.objects import HeldView, ObjectObservation
from dualservo.perception.perceiver import Percept, Perception
from dualservo.perception.settings import ColourClass, PerceptionSettings

__all__ = [
    "ColourClass",
    "HeadEyeCalibration",
    "HeadEyeModel",
    "HeldView",
    "MarkerCandidate",
    "MarkerDetector",
    "ObjectObservation",
    "Percept",
    "Perception",
    "PerceptionSettings",
    "PinholeCamera",
    "StereoHealth",
    "StereoPair",
    "camera_from_state",
    "load_head_eye",
    "stereo_from_state",
]
