"""Eyes that disagree (an uncalibrated head in the large gap): found with widened checks, or said so (issue 10)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from dualservo.evaluation.perception import random_scene
from dualservo.model import NominalModel
from dualservo.perception import Percept, Perception, StereoHealth
from dualservo.perception.objects import ObjectObservation
from dualservo.perception.settings import PerceptionSettings
from dualservo.robot import RobotProfile
from dualservo.sim import SimBackend, SimTruth
from tests.conftest import settings


def _percepts_of_the_wok(profile: RobotProfile, nominal: NominalModel, stereo_error_px: float,
                         views: int = 12) -> tuple[list[Percept], list[float]]:
    """Perceive the wok from ``views`` random head poses of one large-gap robot; errors of found woks [m].

    12 views: since the arms' stops sit where their encoders read the limits (2026-12-25) the random arms of
    these scenes stand a little differently, and of the first 10 views 3, not 4, show the wok whole."""
    backend = SimBackend(settings(seed=61, **{"sim.gap.preset": "large"}), profile)
    perception_settings = dataclasses.replace(backend.settings.perception, stereo_error_px=stereo_error_px)
    perception = Perception(nominal, perception_settings, backend.settings.objects)
    truth, rng = SimTruth(backend), np.random.default_rng(5)
    percepts, errors = [], []
    for _ in range(views):
        random_scene(backend, nominal, rng)
        frame = backend.read().stereo
        assert frame is not None
        percept = perception.perceive(frame, ["wok"])
        percepts.append(percept)
        wok = percept.objects.get("wok")
        if wok is not None and wok.T_world_object is not None:
            T_true = np.linalg.inv(truth.T_kitchen_platform()) @ truth.T_kitchen_object("wok")
            errors.append(float(np.linalg.norm(wok.T_world_object[:3, 3] - T_true[:3, 3])))
    backend.close()
    return percepts, errors


def test_an_uncalibrated_head_rejects_the_wok_and_says_why(profile: RobotProfile, nominal: NominalModel) -> None:
    percepts, errors = _percepts_of_the_wok(profile, nominal, 0.0)
    assert errors == []  # every view's fit is rejected: the two eyes see the wok a few pixels apart
    rejected = [p.rejected_fits["wok"] for p in percepts if "wok" in p.rejected_fits]
    assert len(rejected) >= 4 and min(rejected) > 1.0  # against 0.17 px median with a perfect head
    health = StereoHealth(PerceptionSettings())
    for percept in percepts * 2:
        health.add(percept)
    hint = health.hint()
    assert hint is not None and "calibrat" in hint and "eyes disagree" in hint


def test_widened_stereo_checks_find_it_roughly(profile: RobotProfile, nominal: NominalModel) -> None:
    _, errors = _percepts_of_the_wok(profile, nominal, 2.5)
    assert len(errors) >= 4  # the other views show one handle (no pose) or a handle cut by the image border
    assert max(errors) < 0.008  # 2.3-3.0 mm measured


def _percept(rejected: dict[str, float], located: bool = False, mismatch: float | None = None) -> Percept:
    objects = {"wok": ObjectObservation("wok", np.eye(4))} if located else {}
    return Percept(0.0, 0, None, objects=objects, unmatched_epipolar_px=mismatch, rejected_fits=rejected)


@pytest.mark.parametrize(("rejected", "located", "mismatched", "hinted"), [
    (6, 0, 0, True),  # seen, never fitted: the eyes
    (6, 20, 0, False),  # mostly located; the rejected ones were hands in the way
    (4, 0, 0, False),  # too few to say
    (0, 10, 11, True),  # markers failing only the epipolar check in most frames
    (0, 10, 9, False),
])
def test_the_hint_needs_evidence(rejected: int, located: int, mismatched: int, hinted: bool) -> None:
    health = StereoHealth(PerceptionSettings())
    for k in range(20):
        health.add(_percept({"wok": 2.0} if k < rejected else {}, located=k < located,
                            mismatch=3.5 if k < mismatched else None))
    assert (health.hint() is not None) == hinted


def test_a_calibrated_head_is_not_told_to_calibrate() -> None:
    health = StereoHealth(PerceptionSettings(calibration="head.toml"))
    for _ in range(6):
        health.add(_percept({"wok": 3.9}))
    hint = health.hint()
    assert hint is not None and "although the head was calibrated (head.toml" in hint
    assert "needs calibrating" not in hint


def test_stereo_error_must_be_sensible() -> None:
    with pytest.raises(ValueError, match="stereo_error_px"):
        PerceptionSettings(stereo_error_px=-1.0)


def test_teaching_with_eyes_that_disagree_says_to_calibrate(tmp_path: Path) -> None:
    """An uncalibrated `imperfect-eyes` robot cannot find the wok to teach on; the error says why."""
    from dualservo.errors import DualservoError
    from dualservo.evaluation.trial import teach_robot

    with pytest.raises(DualservoError, match="did not find wok; .*the two eyes disagree, so the head needs calib"):
        teach_robot("wok", 60001, "imperfect-eyes", tmp_path)
