"""Areas of interest and their alternation (paper IV-D1, Fig. 5).

At the start the gaze rests on the central area, to see the whole object
(initialization). Then each hand has an area: the segment between the hand
and its target. If both areas fit one view, the gaze fixates their common
centre and hands and targets are measured in the same stereo pair; otherwise
the gaze alternates, dwelling on each area once it has arrived there. An area
that keeps the gaze from arriving (its hand moving, the head tracking it faster
than the update gate allows) holds it for at most ``area_timeout_s``, unless a
dwell has begun: else the other hand would go unseen for as long as this one
moves.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from dualservo.gaze.ik import FixationIK
from dualservo.gaze.settings import GazeSettings
from dualservo.model import KinematicState
from dualservo.robot.profile import SIDES, Side


@dataclass(frozen=True, slots=True)
class AreaOfInterest:
    """Where to look and for whom."""

    point: np.ndarray  # (3,) fixation point in W
    serves: frozenset[Side]  # hands whose area this view covers (empty: the initialization view)
    label: str


def fits_one_view(ik: FixationIK, q: np.ndarray, points: np.ndarray, margin_px: float,
                  state: KinematicState | None = None) -> tuple[bool, np.ndarray]:
    """Whether fixating the points' centre keeps every point ``margin_px`` inside both images (``state``: a
    kinematic state to reuse for the fixation)."""
    centre = points.mean(axis=0)
    fixation = ik.solve(q, centre)
    if state is None:
        state = ik.nominal.state(fixation.q)
    else:
        state.update(fixation.q)
    stereo = ik.head_eye.stereo(state)
    inside = all(np.all(stereo.camera(side).in_view(points, margin_px)) for side in SIDES)
    return bool(inside and fixation.residual_px < 2.0), centre


class AttentionPlanner:
    """Chooses the area to look at, tick by tick."""

    REPLAN_DISTANCE = 0.02  # [m] areas that moved less than this keep their fit-one-view verdict

    def __init__(self, ik: FixationIK, settings: GazeSettings) -> None:
        self.ik = ik
        self.settings = settings
        self._current: Side = "left"
        self._arrived_at: float | None = None
        self._chosen_at: float | None = None  # when the gaze was turned to the current area
        self._verdict: tuple[np.ndarray, bool, np.ndarray] | None = None  # (points, together, centre)
        self._state = ik.nominal.state()  # the fixation's kinematics (a new state costs more than the check)

    def _fits(self, q: np.ndarray, points: np.ndarray) -> tuple[bool, np.ndarray]:
        """fits_one_view, solved again only when the points have moved (it costs a fixation IK)."""
        cached = self._verdict
        if cached is not None and cached[0].shape == points.shape and \
                float(np.square(cached[0] - points).sum(axis=1).max()) < self.REPLAN_DISTANCE**2:
            return cached[1], points.sum(axis=0) / len(points)  # the mean, without np.mean's overhead
        together, centre = fits_one_view(self.ik, q, points, self.settings.fit_margin_px, self._state)
        self._verdict = (points.copy(), together, centre)
        return together, centre

    def initialization(self, object_centre: np.ndarray) -> AreaOfInterest:
        return AreaOfInterest(np.asarray(object_centre, dtype=float), frozenset(), "initialization")

    def plan(self, time: float, q: np.ndarray, areas: Mapping[Side, tuple[np.ndarray, np.ndarray]],
             arrived: bool) -> AreaOfInterest:
        """``areas``: per hand, (hand position, target position) in W. ``arrived``: the gaze is there."""
        sides = [s for s in SIDES if s in areas]
        if not sides:
            raise ValueError("no area of interest to look at")
        points = np.array([p for s in sides for p in areas[s]])
        if len(sides) == 2:
            together, centre = self._fits(q, points)
            if together:
                self._arrived_at = self._chosen_at = None
                return AreaOfInterest(centre, frozenset(sides), "both")
        if self._current not in sides:
            self._current = sides[0]
        if self._chosen_at is None or len(sides) < 2:  # (one hand's area: its clock starts when both are back)
            self._chosen_at = time
        if not arrived:
            self._arrived_at = None
        elif self._arrived_at is None:
            self._arrived_at = time
        if self._arrived_at is not None:  # dwelling there (a dwell once begun is not cut short)
            done = time - self._arrived_at >= self.settings.dwell_s
        else:  # not there yet: for at most area_timeout_s
            done = 0 < self.settings.area_timeout_s <= time - self._chosen_at
        if len(sides) == 2 and done:
            self._current = "right" if self._current == "left" else "left"
            self._arrived_at, self._chosen_at = None, time
        hand, target = areas[self._current]
        return AreaOfInterest((np.asarray(hand) + np.asarray(target)) / 2, frozenset({self._current}), self._current)
