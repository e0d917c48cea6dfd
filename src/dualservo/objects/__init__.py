"""Object models shared by the simulator (to build) and perception (to recognize)."""

from dualservo.objects.models import CartonModel, CupModel, ObjectCatalog, WokModel

__all__ = ["CartonModel", "CupModel", "ObjectCatalog", "WokModel"]
