"""Robot descriptions and the controller's nominal kinematic model."""

from dualservo.model.nominal import KinematicState, NominalModel

__all__ = ["KinematicState", "NominalModel"]
