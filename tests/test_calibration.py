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
