"""Head-eye calibration (paper II-C): board detection and the recovery of perception accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from dualservo.calibration import detect_board
from dualservo.calibration.run import calibrate_head
from dualservo.evaluation.perception import evaluate
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeCalibration, HeadEyeModel
from dualservo.robot import SIDES, RobotProfile
from dualservo.sim import SimBackend
from tests.conftest import next_frame, settings

EYE_ERROR = {"sim.gap.eye_offset_mm": 2.0, "sim.gap.eye_rotation_deg": 0.5}
BOARD_SCENE = {"scene.board": {}, "scene.objects": {}}


def test_board_corners_come_in_the_model_order(profile: RobotProfile, nominal: NominalModel) -> None:
    """Detected corners against the true board projected with the (exact, gap off) camera model."""
    backend = SimBackend(settings(**{"sim.gap.preset": "off", **BOARD_SCENE}), profile)
    frame = next_frame(backend)
    board = backend.settings.objects.board
    T = backend.world.T_kitchen_board
    assert T is not None
    corners_W = board.corners_B @ T[:3, :3].T + T[:3, 3]
    stereo = HeadEyeModel(nominal).stereo(nominal.state(frame.q_capture))
    for side in SIDES:
        found = detect_board(frame.image(side), board)
        assert found is not None
        error = np.linalg.norm(found - stereo.camera(side).project(corners_W), axis=1).max()
        assert error < 0.3  # [px]
        # Seen upside down, the numbering still follows the board, not the image.
        flipped = detect_board(np.ascontiguousarray(frame.image(side)[::-1, ::-1]), board)
        assert flipped is not None
        height, width = frame.image(side).shape[:2]
        np.testing.assert_allclose(flipped, np.array([width - 1, height - 1]) - found, atol=0.3)
    backend.close()


@pytest.mark.slow
def test_calibration_brings_marker_error_back(tmp_path: object, profile: RobotProfile,
                                              nominal: NominalModel) -> None:
    seeds = range(2)
    baseline = evaluate(settings(), trials_per_seed=20, seeds=seeds)
    broken = evaluate(settings(**EYE_ERROR), trials_per_seed=20, seeds=seeds)
    models = {}
    for seed in seeds:
        backend = SimBackend(settings(seed=seed, **EYE_ERROR, **BOARD_SCENE), profile)
        run = calibrate_head(backend, nominal, backend.settings.objects.board, 20, np.random.default_rng(seed))
        assert run.result.rms_after_px < 0.5 * run.result.rms_before_px
        path = run.result.calibration.save(f"{tmp_path}/head_{seed}.toml")
        models[seed] = HeadEyeModel(nominal, HeadEyeCalibration.load(path))  # through the file, as users do
        backend.close()
    calibrated = evaluate(settings(**EYE_ERROR), trials_per_seed=20, seeds=seeds, head_eye=models)
    rows = []
    for label, errors in (("no head error", baseline), ("head error, nominal model", broken),
                          ("head error, calibrated", calibrated)):
        m = np.array(errors.marker_mm)
        rows.append(f"{label:<28} markers {m.size:>3}  median {np.median(m) if m.size else np.nan:6.2f} mm")
    print("\n" + "\n".join(rows))
    reference = np.median(baseline.marker_mm)
    assert len(calibrated.marker_mm) >= 0.8 * len(baseline.marker_mm)
    assert np.median(calibrated.marker_mm) <= 1.5 * reference
    assert len(broken.marker_mm) < len(baseline.marker_mm) or np.median(broken.marker_mm) > 1.5 * reference


def test_lens_calibration_finds_the_true_lens(any_profile: RobotProfile) -> None:
    """With the board held in several places (``held_boards``), Zhang's method finds each eye's true focal
    length, principal point and distortion (the simulator's lens, ``sim.lens``), on each robot."""
    import contextlib

    from dualservo.calibration.lenses import calibrate_lenses
    from dualservo.calibration.run import LENS_OFF_CENTRE_PX, look_at_board
    from dualservo.evaluation.trial import held_boards

    profile, nominal = any_profile, NominalModel(any_profile)
    scene = settings(seed=60001, robot=profile.name, **{"sim.gap.preset": "imperfect-eyes", **BOARD_SCENE})
    rng = np.random.default_rng(0)
    with SimBackend(scene, profile) as backend, contextlib.ExitStack() as stack:
        held = [stack.enter_context(SimBackend(s, profile)) for s in held_boards(scene)]
        board = scene.objects.board
        views = look_at_board(backend, nominal, board, 12, rng)
        views += [v for other in held for v in look_at_board(other, nominal, board, 8, rng, LENS_OFF_CENTRE_PX)]
        lenses = calibrate_lenses(views, nominal, board)
        for side in SIDES:
            lens = backend.gap.lenses[profile.cameras[side].device]
            fx, fy, cx, cy, k1, k2 = lenses[side]
            # the radial factor over the image's half-diagonal, against the true one
            r2 = np.linspace(0.0, (400 / fx) ** 2, 20)
            radial_error = np.abs((k1 * r2 + k2 * r2**2) - lens.k1 * r2).max() * 400
            print(f"\n{side}: f {fx:.1f}/{fy:.1f} (true {lens.K[0, 0]:.1f}), c ({cx:.1f}, {cy:.1f}) "
                  f"(true ({lens.K[0, 2]:.1f}, {lens.K[1, 2]:.1f})), radial error at the corner {radial_error:.2f} px")
            assert abs(fx - lens.K[0, 0]) < 3.0 and abs(fy - lens.K[1, 1]) < 3.0
            assert np.hypot(cx - lens.K[0, 2], cy - lens.K[1, 2]) < 3.0
            # PR2's 90 deg lens: its corner lies 1.25 focal lengths out (ARMAR-III's 0.74), where the same k1 bends
            # three times as many pixels, and the board's views do not reach it: the fitted k1, k2 extrapolate there
            # (1.2 px on its right eye)
            assert radial_error < (1.0 if profile.cameras[side].fx > 400 else 1.5)


def _oracle_head_eye(seed: int, nominal: NominalModel, root: bool) -> HeadEyeModel:
    """The head-eye model from simulator truth: true mountings, lenses and head encoder offsets (``root``: the
    offset of the head's root joint too, which no board of unknown pose can show)."""
    from dualservo.calibration.lenses import offset_joints
    from dualservo.perception.head_eye import EyeCalibration
    from dualservo.sim import SimTruth

    backend = SimBackend(settings(seed=seed, **{"sim.gap.preset": "imperfect-eyes"}))
    truth, profile = SimTruth(backend), backend.profile
    eyes = {}
    for side in SIDES:
        link = HeadEyeModel(nominal).eyes[side].link_frame
        lens = backend.gap.lenses[profile.cameras[side].device]
        T_link_camera = np.linalg.inv(truth.T_kitchen_body(link)) @ truth.T_kitchen_camera(side)
        eyes[side] = EyeCalibration.from_pose(link, T_link_camera, lens.K, np.array([lens.k1, 0.0]))
    links = {side: eyes[side].link_frame for side in SIDES}
    seen = set(offset_joints(nominal, links)) | {j for j in profile.head.joints if root} | {
        j for j in profile.head.joints if j in profile.head.fixation[1:]}  # ARMAR-III's eye pans
    offsets = {j: float(np.degrees(backend.gap.joint_offsets[j])) for j in profile.head.joints if j in seen}
    backend.close()
    return HeadEyeModel(nominal, HeadEyeCalibration(profile.name, eyes["left"], eyes["right"],
                                                    head_joint_offsets_deg=offsets))


@pytest.mark.slow
def test_calibrated_imperfect_eyes_see_as_well_as_the_truth_allows(tmp_path: object, profile: RobotProfile,
                                                                     nominal: NominalModel) -> None:
    """The `imperfect-eyes` gap (lenses, mountings, head encoders). Uncalibrated, the stereo checks reject the
    markers. After the whole calibration (`calibrate_robot`: the lenses from the board held in several places,
    then the head) the marker error is that of the head-eye model made from simulator truth for all a board can
    show; the head's root joint offset (up to ~0.4 deg here) it cannot show, and it costs millimetres in the
    world frame (not between a hand and an object seen together)."""
    from pathlib import Path

    from dualservo.evaluation.trial import calibrate_robot

    seeds = range(2)
    imperfect = settings(**{"sim.gap.preset": "imperfect-eyes"})
    results = {"perfect eyes (default gap)": evaluate(settings(), trials_per_seed=20, seeds=seeds),
               "imperfect, nominal model": evaluate(imperfect, trials_per_seed=20, seeds=seeds)}
    calibrated = {seed: HeadEyeModel(nominal, HeadEyeCalibration.load(calibrate_robot(seed, "imperfect-eyes",
                                                                                       Path(str(tmp_path)))))
                  for seed in seeds}
    results["imperfect, calibrated"] = evaluate(imperfect, trials_per_seed=20, seeds=seeds, head_eye=calibrated)
    for root in (False, True):
        oracle = {seed: _oracle_head_eye(seed, nominal, root) for seed in seeds}
        label = "truth, root offset too" if root else "truth, what a board shows"
        results[label] = evaluate(imperfect, trials_per_seed=20, seeds=seeds, head_eye=oracle)
    rows = []
    for label, errors in results.items():
        m = np.array(errors.marker_mm)
        rows.append(f"{label:<28} markers {m.size:>3}  median {np.median(m) if m.size else np.nan:6.2f} mm  "
                    f"p90 {np.percentile(m, 90) if m.size else np.nan:6.2f} mm")
    print("\n" + "\n".join(rows))
    perfect = results["perfect eyes (default gap)"].marker_mm
    board = np.median(results["truth, what a board shows"].marker_mm)
    assert len(results["imperfect, nominal model"].marker_mm) < 0.5 * len(perfect)
    assert len(results["imperfect, calibrated"].marker_mm) >= 0.8 * len(perfect)
    assert np.median(results["imperfect, calibrated"].marker_mm) <= 1.2 * board + 0.3
    assert np.median(results["truth, root offset too"].marker_mm) <= 1.5 * np.median(perfect)


def test_a_held_board_the_eyes_cannot_find_is_left_out(profile: RobotProfile, nominal: NominalModel) -> None:
    """One of the places the board is held is out of view: the calibration uses the others and says how many
    views it had of them."""
    import dataclasses

    from dualservo.evaluation.trial import held_boards
    from dualservo.sim.settings import BoardPlacement

    scene = settings(seed=60001, **{"sim.gap.preset": "imperfect-eyes", **BOARD_SCENE})
    away = dataclasses.replace(scene, scene=dataclasses.replace(
        scene.scene, board=BoardPlacement((-1.5, 0.0, 0.98), (-1.0, 0.0, 0.0))))  # behind the robot
    with SimBackend(scene, profile) as backend, SimBackend(away, profile) as hidden, \
            SimBackend(held_boards(scene)[0], profile) as held:
        run = calibrate_head(backend, nominal, scene.objects.board, 12, np.random.default_rng(0), [hidden, held])
    assert 0 < run.lens_views <= 6
    assert run.result.rms_after_px < 0.2
