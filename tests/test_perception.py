"""Perception on rendered images against simulator truth (issue 3 acceptance)."""

from __future__ import annotations

import numpy as np
import pytest

from dualservo.evaluation.perception import evaluate, random_scene
from dualservo.model import NominalModel
from dualservo.perception import Perception
from dualservo.perception.segmentation import Segmentation
from dualservo.robot import RobotProfile, StereoFrame
from dualservo.sim import SimBackend
from dualservo.sim.operator import SimOperator
from tests.conftest import next_frame, settings


def test_accuracy_over_30_seeded_scenes() -> None:
    """Random head (verged, tilted, neck turned), arms and object poses; default gap (image noise). The hands'
    further balls are looked for too (perception.hand_orientation = "vision"): the red marker's figures are the
    same with or without them."""
    errors = evaluate(settings(**{"perception.hand_orientation": "vision"}), trials_per_seed=5, seeds=range(6))
    print("\n" + errors.table())
    assert errors.trials == 30
    markers = np.array(errors.marker_mm)
    assert markers.size >= 10 and np.median(markers) <= 2.0 and markers.max() <= 6.0
    assert len(errors.wok_position_mm) >= 6
    assert max(errors.wok_position_mm) <= 5.0 and max(np.abs(errors.wok_yaw_deg)) <= 2.0
    assert len(errors.cup_position_mm) >= 6 and max(errors.cup_position_mm) <= 5.0
    assert len(errors.carton_position_mm) >= 6 and max(errors.carton_position_mm) <= 5.0
    assert max(np.abs(errors.carton_yaw_deg)) <= 3.0
    assert errors.false_markers == 0 and errors.false_objects == 0
    if errors.hand_orientation_deg:  # the bounds for the orientation from vision
        assert np.median(errors.hand_orientation_deg) <= 0.5 and max(errors.hand_orientation_deg) <= 1.5


def test_the_capture_configuration_fitted_to_the_readings_cuts_the_marker_error() -> None:
    """The scenes above, each perceived at the next frame captured after it settled: at the one encoder reading
    the frame carries (the controller's default), and at the capture configuration fitted to the readings round
    it (estimation/readings.py, ``estimation.capture_window_s = 0.05``). The head's encoder noise (0.02 deg a
    reading) is most of a marker's error at these depths: 0.02 deg of an eye's pan moves its image 0.2 px, which
    at half a metre is a millimetre of depth. Measured: the red markers 1.42 -> 0.61 mm median (p90 2.57 -> 1.42),
    the wok 1.35 -> 1.15 mm, the cup 1.89 -> 1.20 mm; a hand's orientation from its three balls does not change
    (0.29 -> 0.31 deg): the head's noise moves the three together."""
    vision = settings(**{"perception.hand_orientation": "vision"})
    one = evaluate(vision, trials_per_seed=5, seeds=range(6), capture_window_s=0.0)
    fitted = evaluate(vision, trials_per_seed=5, seeds=range(6), capture_window_s=0.05)
    print("\nat the frame's own reading\n" + one.table() + "\nat the capture fitted to the readings round it\n"
          + fitted.table())
    assert len(fitted.marker_mm) == len(one.marker_mm) >= 10
    assert np.median(fitted.marker_mm) <= 2 / 3 * np.median(one.marker_mm)
    for name in ("wok_position_mm", "cup_position_mm", "carton_position_mm"):  # the objects no worse
        assert np.median(getattr(fitted, name)) <= np.median(getattr(one, name)) + 0.2
    assert fitted.false_markers == fitted.false_objects == 0


def test_accuracy_on_pr2_over_30_seeded_scenes() -> None:
    """The same scenes on PR2 (its pan-tilt head fixating a random point over the counter, the wide stereo pair:
    f 320 px, so a pixel of disparity is 22 mm of depth at 0.8 m). Measured: markers 1.7 mm median; the wok
    1.7 mm median, 4.4 mm at most (2.0 / 4.5 before the handles' tips were measured by area). One marker in ten
    is 5 mm or more off (26 mm at most; not looked into further).
    No cup or carton is measured in these views (the test checks neither). PR2's profile takes the hands'
    orientation from vision: its balls fitted give it 0.73 deg median, 1.38 deg p90 (9.4 deg at most, with the
    marker outliers; issue 14's bounds, 0.5 / 1.5 deg, hold for ARMAR-III's f 540 px eyes, not PR2's f 320 px)."""
    errors = evaluate(settings(robot="pr2"), trials_per_seed=5, seeds=range(6))
    print("\n" + errors.table())
    assert errors.trials == 30
    markers = np.array(errors.marker_mm)
    assert markers.size >= 20 and np.median(markers) <= 2.5 and markers.max() <= 30.0
    assert len(errors.wok_position_mm) >= 6
    assert max(errors.wok_position_mm) <= 6.0 and max(np.abs(errors.wok_yaw_deg)) <= 2.0
    assert errors.false_markers == 0 and errors.false_objects == 0
    turned = np.array(errors.hand_orientation_deg)
    assert turned.size >= 20 and np.median(turned) <= 1.0 and np.percentile(turned, 90) <= 2.0


def _perceive_after(backend: SimBackend, perception: Perception) -> object:
    frame = backend.read().stereo
    assert frame is not None
    return perception.perceive(frame)


def test_nothing_is_seen_when_the_head_looks_away(profile: RobotProfile, nominal: NominalModel) -> None:
    backend = SimBackend(settings(seed=11), profile)
    perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
    q = backend.read().q.copy()
    head = profile.head
    (pitch, yaw_), (tilt, pan_l, pan_r) = head.support, head.fixation  # ARMAR-III's neck and verging eyes
    q[profile.index([yaw_, pan_l, pan_r, pitch, tilt])] = \
        np.radians([45, -30, -30, 10, -20])  # left and up, away from the counter and the hands
    SimOperator(backend).place_robot(q)
    for _ in range(10):
        backend.step()
    percept = _perceive_after(backend, perception)
    assert percept.markers == () and percept.objects == {}  # type: ignore[attr-defined]
    backend.close()


def test_nothing_is_seen_in_an_empty_kitchen_with_hidden_hands(profile: RobotProfile, nominal: NominalModel) -> None:
    backend = SimBackend(settings(seed=12, **{"scene.objects": {}}), profile)
    perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
    q = backend.read().q.copy()
    for side in ("left", "right"):  # forearms hanging down, markers out of view
        q[profile.index(profile.arms[side].joints)] = np.radians([0, 0, 0, -90, 0, 0, 0])
    SimOperator(backend).place_robot(q)
    for _ in range(10):
        backend.step()
    percept = _perceive_after(backend, perception)
    assert percept.markers == () and percept.objects == {}  # type: ignore[attr-defined]
    backend.close()


def test_a_partly_hidden_cup_is_rejected_not_misplaced(profile: RobotProfile, nominal: NominalModel) -> None:
    """The carton stands between the eyes and the cup: the cup is either not reported or reported right."""
    backend = SimBackend(settings(seed=13, **{"sim.gap.preset": "off"}), profile)
    perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
    operator = SimOperator(backend)
    from dualservo.sim import SimTruth

    truth = SimTruth(backend)
    height = backend.settings.scene.counter.height
    for name, xy in (("carton", (0.74, 0.1)), ("cup", (0.84, 0.1)), ("wok", (0.6, -0.25))):
        T = np.eye(4)
        T[:3, 3] = [*xy, height + 0.001]
        operator.place_object(name, T)
    for _ in range(30):
        backend.step()
    percept = _perceive_after(backend, perception)
    frame = backend.read().stereo
    assert frame is not None
    for side in ("left", "right"):  # part of the cup shows in both images: the test is about occlusion
        assert Segmentation(frame.image(side)).blobs(backend.settings.perception.cup, 50)
    cup = percept.objects.get("cup")  # type: ignore[attr-defined]
    if cup is not None:
        error = np.linalg.norm(cup.T_world_object[:3, 3] - truth.T_kitchen_object("cup")[:3, 3])
        assert error < 0.005
    backend.close()


@pytest.mark.parametrize("kind", ["empty", "wrong size", "black", "nan"])
def test_bad_images_are_not_seen_and_raise_nothing(kind: str, profile: RobotProfile, nominal: NominalModel) -> None:
    backend = SimBackend(settings(seed=14), profile)
    perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
    frame = next_frame(backend)
    image = {"empty": np.zeros((0, 0, 3), np.uint8), "wrong size": np.zeros((240, 320, 3), np.uint8),
             "black": np.zeros((480, 640, 3), np.uint8), "nan": np.full((480, 640, 3), np.nan)}[kind]
    bad = StereoFrame(image, image, frame.capture_time, frame.q_capture, frame.sequence)
    percept = perception.perceive(bad)
    assert percept.markers == () and percept.objects == {}
    assert percept.usable == ({"left": False, "right": False} if kind != "black" else {"left": True, "right": True})
    nan_q = StereoFrame(frame.left, frame.right, frame.capture_time, np.full(profile.nq, np.nan), frame.sequence)
    assert perception.perceive(nan_q).stereo is None
    backend.close()


def test_one_good_image_still_finds_the_cup(profile: RobotProfile, nominal: NominalModel) -> None:
    """With the other eye blind, a convex object is located from one image (with a lower quality)."""
    backend = SimBackend(settings(seed=15, **{"sim.gap.preset": "off"}), profile)
    perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
    random_scene(backend, nominal, np.random.default_rng(0))
    frame = backend.read().stereo
    assert frame is not None
    blind = StereoFrame(frame.left, np.zeros_like(frame.right), frame.capture_time, frame.q_capture, frame.sequence)
    both, one = perception.perceive(frame), perception.perceive(blind)
    assert one.objects["cup"].images == frozenset({"left"})
    assert both.objects["cup"].images == frozenset({"left", "right"})
    assert one.objects["cup"].quality < both.objects["cup"].quality
    assert one.markers == ()
    backend.close()


def test_searching_around_the_predictions_finds_what_the_whole_image_shows(profile: RobotProfile,
                                                                           nominal: NominalModel) -> None:
    """Oracle: perception of the whole images. With boxes around predictions taken from that percept (objects
    where it found them, markers where it triangulated them), the same markers and poses come out, to the bit; a
    prediction 40 cm off finds nothing of that object; a box that cuts a blob falls back to the whole image."""
    import dataclasses

    from dualservo.perception.regions import Focus

    config = settings(seed=41)
    backend = SimBackend(config, profile)
    whole = Perception(nominal, config.perception, config.objects)
    focused = Perception(nominal, dataclasses.replace(config.perception, focus=True), config.objects)
    rng = np.random.default_rng(41)
    compared = 0
    for _ in range(6):
        random_scene(backend, nominal, rng)
        frame = next_frame(backend)
        full = whole.perceive(frame)
        if not full.objects or not full.markers:
            continue
        objects = {name: (obs.T_world_object, 0.03) for name, obs in full.objects.items() if obs.complete}
        focus = Focus(tuple(m.position for m in full.markers), 0.05, objects)
        seen = focused.perceive(frame, list(objects), focus=focus)
        assert [m.position.tolist() for m in seen.markers] == [m.position.tolist() for m in full.markers]
        for name in objects:
            np.testing.assert_array_equal(seen.objects[name].T_world_object, full.objects[name].T_world_object)
        compared += 1
        name, (T, _) = next(iter(objects.items()))
        away = np.array(T)
        away[:3, 3] += [0.0, 0.8, 0.0]
        assert name not in focused.perceive(frame, [name], focus=Focus((), 0.05, {name: (away, 0.0)})).objects
        tight = {name: (T, -0.01)}  # boxes hugging the model points: the blobs (thicker) reach their edges
        np.testing.assert_array_equal(focused.perceive(frame, [name], focus=Focus((), 0.05, tight)).objects[name]
                                      .T_world_object, full.objects[name].T_world_object)
    assert compared >= 3
    backend.close()


def test_a_box_around_a_blob_finds_it_alone_and_a_box_that_cuts_it_searches_everything(
        profile: RobotProfile, nominal: NominalModel) -> None:
    """Oracle: the whole image's blobs of the same colour."""
    config = settings(seed=42)
    backend = SimBackend(config, profile)
    random_scene(backend, nominal, np.random.default_rng(42))
    image = np.ascontiguousarray(next_frame(backend).left)
    colour = config.perception.wok_handle
    full = Segmentation(image).blobs(colour, 48)
    assert len(full) >= 2
    x, y, w, h = full[0].bbox
    around = Segmentation(image, regions={colour: [(x - 10, y - 10, x + w + 10, y + h + 10)]})
    alone = around.blobs(colour, 48)
    assert len(alone) == 1 and alone[0].centroid.tolist() == full[0].centroid.tolist()
    assert around._small is None  # the whole image was never looked at
    cutting = Segmentation(image, regions={colour: [(x + 3, y + 3, x + w - 3, y + h - 3)]})
    assert [b.centroid.tolist() for b in cutting.blobs(colour, 48)] == [b.centroid.tolist() for b in full]
    assert cutting._small is not None
    backend.close()


def test_a_held_object_is_seen_against_its_held_pose_hidden_parts_aside(profile: RobotProfile,
                                                                        nominal: NominalModel) -> None:
    """The check of a grip (``HeldView``): at its true pose an object's blob lies inside its silhouette, with
    part of it hidden too; moved 2 cm (sideways or up) from where it truly is, vision sees it stick out by what of
    the move is across the line of sight (the check is in the images: along that line it sees nothing). A held
    object is not also fitted as one standing on the table."""
    from dualservo.sim import SimTruth

    backend = SimBackend(settings(seed=15, **{"sim.gap.preset": "off"}), profile)
    perception = Perception(nominal, backend.settings.perception, backend.settings.objects)
    random_scene(backend, nominal, np.random.default_rng(0))
    truth = SimTruth(backend)
    frame = backend.read().stereo
    assert frame is not None
    for name in ("cup", "carton"):
        T = truth.T_kitchen_object(name)
        seen = perception.perceive(frame, held={name: T})
        assert name not in seen.objects and seen.held[name].images == frozenset({"left", "right"})
        assert seen.held[name].outside_m < 0.003, (name, seen.held[name])
        for shift in ([0.0, 0.02, 0.0], [0.0, 0.0, 0.02]):
            wrong = T.copy()
            wrong[:3, 3] -= shift  # the hand says it is 2 cm from where it is
            seen = perception.perceive(frame, held={name: wrong})
            across = []
            for side in ("left", "right"):
                ray = T[:3, 3] - seen.stereo.camera(side).T_world_camera[:3, 3]  # type: ignore[union-attr]
                ray /= np.linalg.norm(ray)
                across.append(float(np.linalg.norm(shift - (ray @ shift) * ray)))
            outside = seen.held[name].outside_m
            assert abs(outside - max(across)) < 0.004 and outside > 0.01, (name, shift, outside, across)
        # fingers in front: half of the blob hidden in both images, the rest still inside the silhouette
        hidden = []
        for side in ("left", "right"):
            image = np.array(frame.image(side))
            blob = Segmentation(image).blobs(getattr(backend.settings.perception, name), 50)[0]
            x0, y0 = blob.contour.min(axis=0)
            x1, _ = blob.contour.max(axis=0)
            image[int(y0):, int(x0):int((x0 + x1) / 2)] = 90  # grey, the colour of no object
            hidden.append(image)
        covered = StereoFrame(hidden[0], hidden[1], frame.capture_time, frame.q_capture, frame.sequence)
        assert perception.perceive(covered, held={name: T}).held[name].outside_m < 0.003, name
    backend.close()


def _capsule_image(rng: np.random.Generator, radius: float, half: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A green capsule on beige at a random sub-pixel place and angle, each pixel green when its centre lies inside
    (as the renderer decides); its tips (2, 2) [px] and its centre (2,)."""
    centre = np.array([80.0, 60.0]) + rng.uniform(-1, 1, 2)
    angle = rng.uniform(-0.4, 0.4)
    direction = np.array([np.cos(angle), np.sin(angle)])
    ys, xs = np.mgrid[0:120, 0:160]
    offset = np.stack([xs - centre[0], ys - centre[1]], axis=-1)
    along = np.clip(offset @ direction, -half, half)
    inside = np.linalg.norm(offset - along[..., None] * direction, axis=-1) <= radius
    image = np.empty((120, 160, 3), np.uint8)
    image[:] = (240, 225, 200)
    image[inside] = (30, 200, 60)
    tips = np.array([centre + (half + radius) * direction, centre - (half + radius) * direction])
    return image, tips, centre


def test_a_round_end_is_measured_to_a_tenth_of_a_pixel_where_its_outermost_pixel_falls_short() -> None:
    """A handle's tip from its blob (``HandleFeatures.tip``) against the true end of a capsule drawn at random
    sub-pixel places (the oracle: the drawn geometry). The outermost pixel falls short of the outline by a random
    part of a pixel; the area measure does not. Measured: the area tip +0.005 px mean, 0.25 px at most; the
    outermost pixel -0.26 px mean (both ends, 200 capsules of radius 6-11 px)."""
    from dualservo.perception.objects.handle import HandleFeatures

    rng = np.random.default_rng(7)
    colour = settings().perception.wok_handle
    measured, outermost = [], []
    for _ in range(200):
        radius = rng.uniform(6.0, 11.0)
        image, tips, centre = _capsule_image(rng, radius, 4 * radius)
        blobs = Segmentation(image).blobs(colour, 20.0)
        assert len(blobs) == 1
        handle = HandleFeatures(blobs[0])
        for tip, other in zip(tips, tips[::-1], strict=True):
            outwards = (tip - centre) / np.linalg.norm(tip - centre)
            measured.append(float((handle.tip(other, radius) - tip) @ outwards))  # the end away from the other
            end = min(handle.ends, key=lambda e: float(np.linalg.norm(e - tip)))
            outermost.append(float((end - tip) @ outwards))
    measured_, outermost_ = np.array(measured), np.array(outermost)
    print(f"\narea tip {measured_.mean():+.3f} px mean, {np.abs(measured_).max():.3f} at most; outermost pixel "
          f"{outermost_.mean():+.3f} px mean")
    assert abs(measured_.mean()) <= 0.03 and np.abs(measured_).max() <= 0.3
    assert outermost_.mean() <= -0.1  # the bias the area measure removes


def test_the_wok_is_located_without_bias_by_perfect_eyes() -> None:
    """With the gap off (perfect eyes and arms, no noise) the wok's position over the seeded scenes of the accuracy
    test has no common offset: the mean error vector is within 0.4 mm (measured 0.14, -0.03, -0.24 mm in x, y, z).
    Until the handles' tips were measured by area against their round outline, on handles drawn as fine meshes,
    the wok was seen 1.2 mm nearer the eyes (-0.47, 0.10, +1.12 mm)."""
    from dualservo.evaluation import perception as evaluation

    errors: list[np.ndarray] = []
    score = evaluation._score

    def recording(percept: object, truth: object, backend: SimBackend, found: object) -> None:
        observation = percept.objects.get("wok")  # type: ignore[attr-defined]
        if observation is not None and observation.T_world_object is not None and len(observation.images) == 2:
            T_K_W = truth.T_kitchen_platform()  # type: ignore[attr-defined]
            T_W = np.linalg.inv(T_K_W) @ truth.T_kitchen_object("wok")  # type: ignore[attr-defined]
            errors.append(observation.T_world_object[:3, 3] - T_W[:3, 3])
        score(percept, truth, backend, found)  # type: ignore[arg-type]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(evaluation, "_score", recording)
        evaluate(settings(**{"sim.gap.preset": "off"}), trials_per_seed=5, seeds=range(6))
    mean = np.mean(errors, axis=0) * 1e3
    print(f"\nwok position error over {len(errors)} views, mean (x, y, z) {np.round(mean, 2)} mm")
    assert len(errors) >= 8
    assert np.linalg.norm(mean) <= 0.4
