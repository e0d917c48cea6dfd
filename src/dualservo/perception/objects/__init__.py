"""Object localization: one localizer per object model, all returning :class:`ObjectObservation`."""

from dualservo.objects import ObjectCatalog
from dualservo.perception.objects.base import HeldView, ObjectLocalizer, ObjectObservation
from dualservo.perception.objects.silhouette import CartonLocalizer, CupLocalizer
from dualservo.perception.objects.wok import WokLocalizer
from dualservo.perception.settings import PerceptionSettings


def make_localizers(settings: PerceptionSettings, catalog: ObjectCatalog) -> dict[str, ObjectLocalizer]:
    """One localizer per object of the catalog, by object name."""
    return {
        "wok": WokLocalizer(settings, catalog.wok),
        "cup": CupLocalizer(settings, catalog.cup),
        "carton": CartonLocalizer(settings, catalog.carton),
    }


__all__ = ["HeldView", "ObjectLocalizer", "ObjectObservation", "make_localizers"]
