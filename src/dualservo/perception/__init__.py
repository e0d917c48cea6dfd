"""Perception with an active stereo head: cameras, markers, objects (paper II)."""

from dualservo.perception.camera import PinholeCamera, camera_from_state, stereo_from_state

__all__ = ["PinholeCamera", "camera_from_state", "stereo_from_state"]
