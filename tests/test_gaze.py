"""Active gaze (paper IV-A, IV-D1): fixation, update gating, areas of interest, search."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from dualservo.gaze import AttentionPlanner, FixationIK, GazeSearch, SearchArea, UpdateGate, search_points
from dualservo.gaze.settings import GazeSettings
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeModel, Perception
from dualservo.robot import SIDES, RobotProfile
from dualservo.sim import SimBackend, SimTruth
from tests.conftest import settings
from tests.rig import Rig

NEAR = [(0.62, 0.05, 1.0), (0.7, -0.12, 0.95), (0.55, 0.15, 1.05)]  # within the eyes' range from the ready gaze
FAR = [(0.5, 0.55, 1.0), (0.35, -0.45, 0.95)]  # the eyes alone cannot reach these


def _probe_pixels(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., k].astype(int) for k in range(3))
    mask = ((r > 150) & (g > 150) & (b < 90)).astype(np.uint8)  # the self-lit yellow probes
    count, _, stats, centroids = cv2.connectedComponentsWithStats(mask)
    return np.array([centroids[k] for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= 4])


@pytest.mark.parametrize(("target", "needs_neck"), [(t, False) for t in NEAR] + [(t, True) for t in FAR])
def test_fixation_centres_the_target_in_both_images(target: tuple[float, float, float], needs_neck: bool,
                                                    profile: RobotProfile, nominal: NominalModel) -> None:
    """A rendered probe at the target lands within 5 px of both image centres (the oracle is the image)."""
    backend = SimBackend(settings(seed=31, **{"scene.objects": {}, "scene.probes": [target]}), profile)
    rig = Rig(backend, nominal)
    neck = profile.index(profile.head.support)
    neck_before = backend.read().q[neck].copy()
    rig.look_at(np.array(target))  # W is the kitchen frame here: the robot starts at its origin
    rig.run(1.5)
    rig.run(0.1)
    frame = backend.read().stereo
    assert frame is not None
    worst = 0.0
    for side in SIDES:
        camera = profile.cameras[side]
        pixels = _probe_pixels(frame.image(side))
        assert len(pixels) == 1, f"{side}: probe not seen"
        worst = max(worst, float(np.linalg.norm(pixels[0] - [camera.cx, camera.cy])))
    neck_moved = float(np.degrees(np.max(np.abs(backend.read().q[neck] - neck_before))))
    print(f"\ntarget {target}: {worst:.2f} px from the centres, neck moved {neck_moved:.2f} deg")
    assert worst <= 5.0
    if needs_neck:
        assert neck_moved > 2.0
    else:
        assert neck_moved < 0.1  # encoder noise only
    backend.close()


def test_no_visual_update_while_the_gaze_turns_fast(profile: RobotProfile, nominal: NominalModel) -> None:
    """Gaze shifts back and forth; every frame the estimator used was captured while the head was slow."""
    backend = SimBackend(settings(seed=32), profile)
    truth = SimTruth(backend)
    rig = Rig(backend, nominal)
    gaze = profile.index(profile.head.gaze_joints)
    dofs = backend._dof[gaze]
    true_speed: dict[float, float] = {}
    used_fast = used = 0
    for k in range(8):
        rig.look_at(np.array([0.62, 0.2 * (-1) ** k, 0.95]))
        for _ in range(60):
            true_speed[round(backend.time, 4)] = float(np.linalg.norm(backend.data.qvel[dofs]))
            before = len(rig.updates)
            rig.tick()
            if len(rig.updates) > before:
                used += 1
                capture = rig.updates[-1][0]
                near = [v for t, v in true_speed.items() if abs(t - capture) <= 0.006]
                used_fast += int(max(near) > backend.settings.gaze.update_speed_limit)
    backend.close()
    del truth
    print(f"\n{used} frames used, {rig.gate.blocked} blocked during gaze shifts, "
          f"{used_fast} used while the true gaze speed exceeded the limit")
    assert used >= 20 and rig.gate.blocked >= 20
    assert used_fast == 0


def test_the_gate_counts_what_it_lets_through() -> None:
    gate = UpdateGate(speed_limit=0.1, settle_s=0.05)
    gate.record(0.0, np.array([0.0, 0.0]))
    gate.record(1.0, np.array([0.5, 0.5]))  # a saccade from 1.0 s
    gate.record(1.2, np.array([0.01, 0.0]))  # slow again from 1.2 s
    assert gate.allows(0.9)
    assert not gate.allows(1.1)
    assert not gate.allows(1.22)  # not yet settled
    assert gate.allows(1.3)
    assert (gate.passed, gate.blocked) == (2, 2)


def test_areas_alternate_when_they_do_not_fit_and_merge_when_they_do(nominal: NominalModel,
                                                                     profile: RobotProfile) -> None:
    ik = FixationIK(nominal, HeadEyeModel(nominal))
    planner = AttentionPlanner(ik, GazeSettings(dwell_s=0.3))
    q = profile.posture("ready")
    apart = {"left": (np.array([0.45, 0.35, 1.05]), np.array([0.62, 0.38, 0.97])),
             "right": (np.array([0.45, -0.35, 1.05]), np.array([0.62, -0.38, 0.97]))}
    served = []
    for k in range(40):  # 2 s at 20 Hz, always "arrived"
        served.append(planner.plan(k * 0.05, q, apart, arrived=True).serves)
    assert frozenset({"left"}) in served and frozenset({"right"}) in served
    assert frozenset({"left", "right"}) not in served
    switches = sum(1 for a, b in zip(served, served[1:], strict=False) if a != b)
    assert 4 <= switches <= 8  # dwell 0.3 s each over 2 s
    close = {"left": (np.array([0.5, 0.06, 1.0]), np.array([0.62, 0.08, 0.97])),
             "right": (np.array([0.5, -0.06, 1.0]), np.array([0.62, -0.08, 0.97]))}
    area = planner.plan(3.0, q, close, arrived=True)
    assert area.serves == frozenset({"left", "right"})  # one stereo pair sees hands and targets


def test_search_sweeps_until_the_target_is_found_or_says_it_is_not(profile: RobotProfile,
                                                                    nominal: NominalModel) -> None:
    area = SearchArea(x=(0.5, 0.8), y=(-0.45, 0.45), z=0.95, columns=4, rows=2)
    for present in (True, False):
        objects = {"cup": {"position": [0.62, 0.42]}} if present else {}
        backend = SimBackend(settings(seed=33, **{"scene.objects": objects}), profile)
        rig = Rig(backend, nominal)
        perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
        first = backend.read()
        while first.stereo is None:
            backend.step()
            first = backend.read()
        assert "cup" not in perception.perceive(first.stereo).objects  # not in the starting view
        search = GazeSearch(area)
        found = None
        status = search.status()
        while not status.exhausted:
            assert status.point is not None
            rig.look_at(status.point)
            rig.run(0.9)
            frame = backend.read().stereo
            assert frame is not None
            if "cup" in perception.perceive(frame).objects:
                found = status.index
                break
            status = search.next()
        backend.close()
        if present:
            assert found is not None, "the cup was in the search area but not found"
        else:
            assert found is None and status.exhausted and status.index == len(search_points(area))


def test_the_search_dwells_at_each_point_only_once_the_gaze_is_there() -> None:
    search = GazeSearch(SearchArea(x=(0.5, 0.8), y=(-0.4, 0.4), z=0.95, columns=2, rows=1))
    for t in (0.0, 0.5, 1.0):  # the gaze not there yet: no time counts
        search.dwell(False, t, 0.9)
    assert search.status().index == 0
    for t in (1.0, 1.5, 1.85):
        search.dwell(True, t, 0.9)
    assert search.status().index == 0
    search.dwell(True, 2.0, 0.9)  # more than 0.9 s after it arrived
    assert search.status().index == 1
    search.dwell(True, 2.5, 0.9)  # the next point's dwell starts anew
    search.restart()  # and a restart forgets it
    search.dwell(True, 3.5, 0.9)
    assert search.status().index == 0


def test_the_analytic_image_jacobian_is_the_finite_difference_one(profile: RobotProfile,
                                                                  nominal: NominalModel) -> None:
    """Oracle: central differences of the projection through the head-eye model's cameras (PinholeCamera), at
    random head configurations and targets in front of the robot."""
    ik = FixationIK(nominal, HeadEyeModel(nominal), jacobian="analytic")
    joints = np.concatenate([ik.neck, ik.eyes])
    rng = np.random.default_rng(11)
    offsets = np.array([[3.0, -2.0], [0.0, 5.0]])
    for _ in range(10):
        q = profile.posture("tucked")
        q[joints] = rng.uniform(nominal.lower[joints] * 0.6, nominal.upper[joints] * 0.6)
        target = rng.uniform([0.5, -0.5, 0.7], [1.4, 0.5, 1.3])
        errors, J = ik.image_jacobian(q, target, offsets, joints)
        np.testing.assert_allclose(errors, ik._image_error(q, target, offsets), atol=1e-9)
        numeric = np.empty_like(J)
        for k, joint in enumerate(joints):
            dq = np.zeros_like(q)
            dq[joint] = 1e-6
            numeric[:, k] = (ik._image_error(q + dq, target, offsets) - ik._image_error(q - dq, target, offsets)) / 2e-6
        assert np.abs(J - numeric).max() < 1e-5 * max(1.0, np.abs(numeric).max())


def test_analytic_and_numeric_fixation_agree(profile: RobotProfile, nominal: NominalModel) -> None:
    """The same fixation either way (to 1e-5 rad), with the neck where the eyes alone cannot reach."""
    head_eye = HeadEyeModel(nominal)
    numeric, analytic = FixationIK(nominal, head_eye), FixationIK(nominal, head_eye, jacobian="analytic")
    q = profile.posture("tucked")
    rng = np.random.default_rng(12)
    necks = 0
    for target in [*NEAR, *FAR, *rng.uniform([0.45, -0.6, 0.7], [1.5, 0.6, 1.3], (8, 3))]:
        a, b = numeric.solve(q, np.array(target)), analytic.solve(q, np.array(target))
        assert a.uses_neck == b.uses_neck
        assert np.abs(a.q - b.q).max() < 1e-5 and b.residual_px < 0.5
        necks += b.uses_neck
    assert necks >= 2  # both branches compared
    with pytest.raises(ValueError, match="jacobian"):
        FixationIK(nominal, head_eye, jacobian="symbolic")


def test_an_area_the_gaze_cannot_arrive_at_holds_it_only_so_long(nominal: NominalModel,
                                                                  profile: RobotProfile) -> None:
    """A hand whose area moves faster than the head may track it and still see never lets the gaze arrive; the
    other hand gets its turn after ``area_timeout_s`` all the same (found on the large gap: the right hand went
    unseen through a whole approach and its thumb met the counter). Oracle: the clock; 0 keeps the paper's rule."""
    ik = FixationIK(nominal, HeadEyeModel(nominal))
    q = profile.posture("ready")
    apart = {"left": (np.array([0.45, 0.35, 1.05]), np.array([0.62, 0.38, 0.97])),
             "right": (np.array([0.45, -0.35, 1.05]), np.array([0.62, -0.38, 0.97]))}
    for timeout in (1.0, 0.0):
        planner = AttentionPlanner(ik, GazeSettings(dwell_s=0.3, area_timeout_s=timeout))
        served = [(k * 0.05, planner.plan(k * 0.05, q, apart, arrived=False).serves) for k in range(60)]
        switched = [t for (t, a), (_, b) in zip(served, served[1:], strict=False) if a != b]
        if timeout:
            assert switched == pytest.approx([1.0, 2.0], abs=0.051)  # each hand held for 1 s, then the other
        else:
            assert switched == [] and served[-1][1] == frozenset({"left"})
    with pytest.raises(ValueError, match="area_timeout_s"):
        GazeSettings(area_timeout_s=-1.0)


def test_a_dwell_once_begun_is_not_cut_short_by_the_timeout(nominal: NominalModel, profile: RobotProfile) -> None:
    """The gaze arrives 1.2 s after turning to the left area (its timeout 1.5 s): it still dwells the whole 0.4 s
    and turns to the right at 1.6 s (at 20 Hz, the tick of 1.6 or 1.65 s). Oracle: the clock."""
    ik = FixationIK(nominal, HeadEyeModel(nominal))
    q = profile.posture("ready")
    apart = {"left": (np.array([0.45, 0.35, 1.05]), np.array([0.62, 0.38, 0.97])),
             "right": (np.array([0.45, -0.35, 1.05]), np.array([0.62, -0.38, 0.97]))}
    planner = AttentionPlanner(ik, GazeSettings(dwell_s=0.4, area_timeout_s=1.5))
    served = [(k * 0.05, planner.plan(k * 0.05, q, apart, arrived=k * 0.05 >= 1.2 - 1e-9).serves)
              for k in range(40)]
    first_right = next(t for t, serves in served if serves == frozenset({"right"}))
    assert 1.6 - 1e-9 <= first_right <= 1.65 + 1e-9  # the tick the dwell ends (cut short, it would be 1.5)
