"""Perception of one stereo frame: cameras at capture, hand markers and objects (paper II).

:class:`Perception` is the one entry point: give it a :class:`StereoFrame`,
get a :class:`Percept`. Images that are empty, of the wrong size or not finite
count as not seen; nothing here raises on bad sensor data.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from dualservo.errors import SettingsError
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.objects import ObjectCatalog
from dualservo.perception.camera import StereoPair
from dualservo.perception.head_eye import HeadEyeModel
from dualservo.perception.markers import MarkerCandidate, MarkerDetector
from dualservo.perception.objects import HeldView, ObjectLocalizer, ObjectObservation, make_localizers
from dualservo.perception.regions import Box, Focus, search_regions
from dualservo.perception.segmentation import Segmentation, valid_image
from dualservo.perception.settings import ColourClass, PerceptionSettings
from dualservo.perception.table import TableEdgeDetector, TableEstimate
from dualservo.robot.profile import SIDES, Side
from dualservo.robot.types import StereoFrame


@dataclass(frozen=True, slots=True)
class Percept:
    """Everything perceived in one stereo frame."""

    capture_time: float  # [s]
    sequence: int
    stereo: StereoPair | None  # cameras at capture; None if the encoder readings were unusable
    markers: tuple[MarkerCandidate, ...] = ()
    objects: dict[str, ObjectObservation] = field(default_factory=dict)  # only those seen
    usable: dict[Side, bool] = field(default_factory=dict)  # which images could be processed
    seconds: float = 0.0  # wall time of perception [s]
    # a ball seen in both images whose pairing failed only the epipolar check: its distance [px] (see markers)
    unmatched_epipolar_px: float | None = None
    table: TableEstimate | None = None  # the counter's edge, when it was asked for and seen
    # objects seen in both eyes whose fit was rejected only for its residual: the residual [px] (see ObjectLocalizer)
    rejected_fits: dict[str, float] = field(default_factory=dict)
    image_seconds: float = 0.0  # [s] waiting for the images (a simulator draws them when first looked at)
    held: dict[str, HeldView] = field(default_factory=dict)  # held objects seen against their hands' poses


class Perception:
    def __init__(self, nominal: NominalModel, settings: PerceptionSettings, catalog: ObjectCatalog,
                 head_eye: HeadEyeModel | None = None) -> None:
        self.nominal = nominal
        self.profile = nominal.profile
        self.settings = settings = settings.for_robot(self.profile.hand_orientation)
        self.catalog = catalog
        self.head_eye = head_eye if head_eye is not None else HeadEyeModel(nominal)
        radius = {self.profile.arms[s].marker_radius for s in SIDES}
        self.markers = MarkerDetector(settings, max(radius))
        self.localizers: dict[str, ObjectLocalizer] = make_localizers(settings, catalog)
        self.table = TableEdgeDetector(settings)
        self._state = nominal.state()  # at rest until the first frame
        # [m] the farthest a hand's pose marker sits from its wrist marker (their search boxes reach that far)
        self._pose_reach = max((float(np.linalg.norm(self._state.T(self.profile.arms[s].marker_frame, frame)[:3, 3]))
                                for s in SIDES for frame in self.profile.arms[s].pose_marker_frames), default=0.0)
        if settings.orientation_from_vision and any(
                len(self.profile.arms[s].pose_marker_frames) != len(settings.pose_markers) for s in SIDES):
            raise SettingsError("perception.hand_orientation = 'vision' needs every arm's pose_marker_frames "
                                f"(robot profile) to match perception.pose_markers ({len(settings.pose_markers)} "
                                "colours)")

    def _regions(self, focus: Focus | None, stereo: StereoPair) -> dict[Side, dict[ColourClass, list[Box]]]:
        if focus is None or not self.settings.focus:
            return {}
        extents = {}
        for name in focus.objects:
            extent = self.localizers[name].extent()
            if extent is None:
                return {}
            extents[name] = extent
        pose = self.settings.pose_markers if self.settings.orientation_from_vision else ()
        return search_regions(focus, stereo, self.settings.marker, extents, pose_markers=pose,
                              pose_reach=self._pose_reach)

    def usable_readings(self, frame: StereoFrame) -> bool:
        """The frame's capture readings are a finite joint vector of the robot's size."""
        q = np.asarray(frame.q_capture, dtype=float)
        return q.shape == (self.profile.nq,) and bool(np.all(np.isfinite(q)))

    def perceive(self, frame: StereoFrame, objects: Iterable[str] | None = None,
                 priors: Mapping[str, np.ndarray] | None = None, capture: KinematicState | None = None,
                 table_height: float | None = None, focus: Focus | None = None,
                 held: Mapping[str, np.ndarray] | None = None) -> Percept:
        """Markers and the named objects (default all) in ``frame``; ``priors`` help label partial views.

        ``held``: objects carried by a hand, at the pose the hand predicts (eq. 6); they are not fitted as
        objects on the table but checked against that pose (:class:`HeldView`).

        ``capture`` is the kinematic state of the frame's capture readings, if the caller has it.
        With ``table_height`` [m] the counter's edge is found too, cast onto that height. With ``focus`` (and
        ``settings.focus``) markers and objects are searched only around where it predicts them.
        """
        start = time.perf_counter()
        if not self.usable_readings(frame):
            return Percept(frame.capture_time, frame.sequence, None, usable={s: False for s in SIDES},
                           seconds=time.perf_counter() - start)
        if capture is None:
            self._state.update(frame.q_capture)
            capture = self._state
        stereo = self.head_eye.stereo(capture)
        waiting = time.perf_counter()
        images = {side: frame.image(side) for side in SIDES}
        image_seconds = time.perf_counter() - waiting
        segmentations = self._segment(images, stereo, self._regions(focus, stereo))
        usable = {side: segmentations[side] is not None for side in SIDES}
        markers: list[MarkerCandidate] = []
        mismatch = None
        left, right = segmentations["left"], segmentations["right"]
        if left is not None and right is not None:
            markers = self.markers.detect_all(left, right, stereo)
            mismatch = self.markers.unmatched_epipolar_px
        carried = dict(held or {})
        views = {}
        for name, T_held in carried.items():
            view = self.localizers[name].held_view(segmentations, stereo, T_held, frame.capture_time)
            if view is not None:
                views[name] = view
        names = [n for n in (self.localizers if objects is None else objects) if n not in carried]
        found, rejected = self._localize(names, segmentations, stereo, priors)
        table = self.table.detect(segmentations, stereo, table_height) if table_height is not None else None
        return Percept(frame.capture_time, frame.sequence, stereo, tuple(markers), found, usable,
                       time.perf_counter() - start - image_seconds, mismatch, table, rejected, image_seconds, views)

    def _segment(self, images: Mapping[Side, object], stereo: StereoPair,
                 regions: Mapping[Side, dict[ColourClass, list[Box]]]) -> dict[Side, Segmentation | None]:
        """Each usable image segmented (None for one that is not), its findings taken to the ideal pinhole image
        if the eye has a lens distortion."""
        segmentations: dict[Side, Segmentation | None] = {}
        for side in SIDES:
            camera = self.profile.cameras[side]
            image = valid_image(images[side], (camera.height, camera.width))
            eye = stereo.camera(side)
            undistort = eye.undistort if eye.distortion is not None else None
            segmentations[side] = (Segmentation(image, regions=regions.get(side), undistort=undistort)
                                   if image is not None else None)
        return segmentations

    def _localize(self, names: list[str], segmentations: dict[Side, Segmentation | None], stereo: StereoPair,
                  priors: Mapping[str, np.ndarray] | None) -> tuple[dict[str, ObjectObservation], dict[str, float]]:
        """The named objects where they stand (those seen), and the residuals of whole views rejected for them."""
        found: dict[str, ObjectObservation] = {}
        rejected: dict[str, float] = {}
        for name in names:
            localizer = self.localizers[name]
            localizer.rejected_fit_px = None
            observation = localizer.localize(segmentations, stereo, priors.get(name) if priors else None)
            if observation is not None:
                found[name] = observation
            elif localizer.rejected_fit_px is not None:
                rejected[name] = localizer.rejected_fit_px
        return found, rejected
