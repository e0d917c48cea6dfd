"""Object models shared by the simulator (to build) and perception (to recognize)."""

from dualservo.objects.models import CalibrationBoard, CartonModel, CupModel, ObjectCatalog, WokModel

__all__ = ["CalibrationBoard", "CartonModel", "CupModel", "ObjectCatalog", "WokModel"]
