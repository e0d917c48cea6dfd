"""Robot descriptions and the controller's nominal kinematic model."""

from dualservo.model.calibration import ArmCalibration, ArmKinematics
from dualservo.model.nominal import KinematicState, NominalModel, load_nominal

__all__ = ["ArmCalibration", "ArmKinematics", "KinematicState", "NominalModel", "load_nominal"]
