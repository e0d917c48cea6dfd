"""Estimation (paper II-B, IV-B): hands out of view, marker allocation, object prediction."""

from __future__ import annotations

import numpy as np
import pytest

from dualservo.estimation import EstimationSettings, ObjectTracker, allocate
from dualservo.estimation.hand import HandEstimator
from dualservo.geometry import rotation_angle
from dualservo.model import KinematicState, NominalModel
from dualservo.perception import ObjectObservation
from dualservo.robot import SIDES, Command, RobotProfile, Side
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.operator import SimOperator
from tests.conftest import settings
from tests.rig import Rig


def test_allocation_goes_to_the_nearest_hand_within_the_radius() -> None:
    predicted = {"left": np.array([0.5, 0.05, 1.0]), "right": np.array([0.5, -0.05, 1.0])}
    detections = [np.array([0.5, -0.04, 1.0]), np.array([0.5, 0.07, 1.01]), np.array([0.9, 0.0, 1.0]),
                  np.array([0.5, -0.02, 1.0])]
    allocation = allocate(detections, predicted, radius=0.05)
    assert allocation.assigned == {"right": 0, "left": 1}
    assert set(allocation.rejected) == {2, 3}  # too far, and the right hand already has a nearer one


def test_a_hand_never_seen_takes_its_first_marker_from_farther_away(profile: RobotProfile,
                                                                    nominal: NominalModel) -> None:
    """Oracle: the radii themselves. A marker 8 cm from the kinematic prediction of a hand never seen goes to it
    with first_fix_radius = 10 cm, not with the default; once that hand has been fixed, 8 cm is too far again."""
    from dualservo.estimation import StateEstimator
    from dualservo.perception import Percept
    from dualservo.perception.markers import MarkerCandidate

    q = profile.posture("tucked")
    capture = nominal.state(q)
    allocations = {}
    for first in (0.0, 0.10):
        estimator = StateEstimator(nominal, EstimationSettings(first_fix_radius=first), [])
        predicted = estimator.hands["left"].predicted_marker(capture)
        off = predicted + np.array([0.0, 0.0, 0.08])

        def frame(time: float, position: np.ndarray) -> Percept:
            marker = MarkerCandidate(position, {"left": np.zeros(2), "right": np.zeros(2)},
                                     {"left": 5.0, "right": 5.0}, 0.0, 0.0)
            return Percept(time, 0, None, (marker,))

        allocations[first] = estimator.visual_update(frame(0.0, off), capture).hands_fixed
        if first > 0:
            moved = estimator.hands["left"].predicted_marker(capture) + np.array([0.0, 0.0, 0.08])
            assert estimator.visual_update(frame(0.1, moved), capture).hands_fixed == frozenset()
    assert allocations[0.0] == frozenset() and allocations[0.10] == frozenset({"left"})


def test_a_hand_that_travelled_unseen_is_found_again_farther_away(profile: RobotProfile,
                                                                   nominal: NominalModel) -> None:
    """Oracle: the radius, clip(sigma, allocation_radius, first_fix_radius) with sigma = visual_sigma +
    travel_sigma * travel. After a fix, a marker 7 cm from the prediction is rejected where the hand is, and still
    after 0.3 m of travel (sigma 3.2 cm); after 1 m of travel (the platform driven on, sigma over 10 cm) it is the
    hand's: its kinematics may have drifted that far, and a hand locked out for good would never be seen again."""
    from dualservo.estimation import StateEstimator
    from dualservo.perception import Percept
    from dualservo.perception.markers import MarkerCandidate

    def frame(time: float, position: np.ndarray) -> Percept:
        marker = MarkerCandidate(position, {"left": np.zeros(2), "right": np.zeros(2)},
                                 {"left": 5.0, "right": 5.0}, 0.0, 0.0)
        return Percept(time, 0, None, (marker,))

    q = profile.posture("tucked")
    x = profile.index(profile.platform.joints)[0]  # the platform's forward joint: the hand travels with it
    settings = EstimationSettings(allocation_radius=0.05, first_fix_radius=0.10, travel_sigma=0.1)
    fixed = {}
    for travel, off_by in ((0.0, 0.07), (0.3, 0.07), (1.0, 0.07), (2.0, 0.12)):
        estimator = StateEstimator(nominal, settings, [])
        start = nominal.state(q)
        assert estimator.visual_update(frame(0.0, estimator.hands["left"].predicted_marker(start)),
                                       start).hands_fixed == frozenset({"left"})
        moved = q.copy()
        moved[x] += travel
        capture = nominal.state(moved)
        off = estimator.hands["left"].predicted_marker(capture) + np.array([0.0, off_by, 0.0])
        fixed[travel] = estimator.visual_update(frame(1.0, off), capture).hands_fixed
    # the radius stops at first_fix_radius: 12 cm off is no hand's, however far it went
    assert fixed == {0.0: frozenset(), 0.3: frozenset(), 1.0: frozenset({"left"}), 2.0: frozenset()}


def _record(rig: Rig, truth: SimTruth, side: Side, estimated: list[float], kinematic: list[float],
            turned: list[float] | None = None, turned_fk: list[float] | None = None) -> None:
    """True TCP errors [mm] of the fused estimate and of nominal FK alone (and their orientations' [deg])."""
    estimate = rig.estimator.estimate(rig.nominal.state(rig.backend.read().q), rig.backend.time).hands[side]
    T_K_W = truth.T_kitchen_platform()  # the platform has not moved: W is its frame
    T_W_tcp = np.linalg.solve(T_K_W, truth.T_kitchen_tcp(side))
    estimated.append(float(np.linalg.norm(estimate.position - T_W_tcp[:3, 3])) * 1e3)
    kinematic.append(float(np.linalg.norm(estimate.T_world_tcp_kinematic[:3, 3] - T_W_tcp[:3, 3])) * 1e3)
    if turned is not None and turned_fk is not None:
        turned.append(float(np.degrees(rotation_angle(estimate.T_world_tcp[:3, :3], T_W_tcp[:3, :3]))))
        turned_fk.append(float(np.degrees(rotation_angle(estimate.T_world_tcp_kinematic[:3, :3], T_W_tcp[:3, :3]))))


def _calibrated(nominal: NominalModel, seed: int, poses: int = 24) -> NominalModel:
    """The nominal model with the arms of the robot ``seed`` draws calibrated as `dualservo calibrate arms` does
    it: nothing on the counter, ``poses`` configurations of each arm."""
    from dualservo.calibration.arms import calibrate_arms
    from dualservo.perception import HeadEyeModel

    with SimBackend(settings(seed=seed, **{"scene.objects": {}}), nominal.profile) as backend:
        calibration = calibrate_arms(backend, nominal, HeadEyeModel(nominal), backend.settings.perception, poses,
                                     np.random.default_rng(seed))
    return NominalModel(nominal.profile, calibration)


@pytest.mark.parametrize(("orientation", "arms_calibrated"), [("kinematics", False), ("vision", False),
                                                              ("vision", True)])
def test_a_hand_out_of_view_is_estimated_from_its_last_offset(profile: RobotProfile, nominal: NominalModel,
                                                              orientation: str, arms_calibrated: bool) -> None:
    """Both hands seen, then the gaze turns away and each hand moves 5 and then 10 cm (eq. 1-2). With the
    orientation from kinematics (the paper) FK's orientation error turns the marker-to-TCP offset; with the
    hand's balls fitted (perception.hand_orientation = "vision") the offset is one on SE(3). The errors that grow
    with the motion are the arm's kinematics', which one offset cannot follow. With the arms calibrated first
    (`dualservo calibrate arms`, 24 configurations of each arm, nothing on the counter) forward kinematics alone
    is off by about 0.8 mm (15 uncalibrated); the fused estimate's worst case after 10 cm falls from 8.5 to 2.0 mm,
    within issue 14's bound of 3 mm (2.2 mm until the calibration fitted the hand's weight on the wrist sensor too;
    3.6 mm until it triangulated its balls at the mean reading, 2026-12-25; 5.7 mm until the arms' stops sat where
    their encoders read the limits: two seeds' shoulders were pressed on at a stop)."""
    rows: dict[int, list[float]] = {0: [], 5: [], 10: []}
    raw: dict[int, list[float]] = {0: [], 5: [], 10: []}
    turned: dict[int, list[float]] = {0: [], 5: [], 10: []}
    turned_fk: list[float] = []
    for seed in range(5):
        backend = SimBackend(settings(seed=seed, **{"perception.hand_orientation": orientation}), profile)
        truth = SimTruth(backend)
        rig = Rig(backend, _calibrated(nominal, seed) if arms_calibrated else nominal)
        for side in SIDES:  # 4 cm inwards, so that the eyes see the outer balls too
            rig.move_tcp(side, np.array([0.0, -0.04 if side == "left" else 0.04, 0.0]))
        state = nominal.state(backend.read().q)
        markers = [state.T_world(profile.arms[s].marker_frame)[:3, 3] for s in SIDES]
        rig.look_at(np.mean(markers, axis=0) + [0.1, 0.0, -0.05])  # both hands well inside the view
        rig.run(1.2)
        assert all(rig.estimator.hands[s].fix_time is not None for s in SIDES)
        if orientation == "vision":
            assert all(rig.estimator.hands[s].rotation is not None for s in SIDES)
        for side in SIDES:
            _record(rig, truth, side, rows[0], raw[0], turned[0], turned_fk)
        rig.look_at(np.array([0.9, 0.0, 0.95]))  # far end of the counter: hands out of view
        rig.run(0.8)
        fixes_before = len([u for u in rig.updates if u[1]])
        for side in SIDES:
            moved = 0
            direction = np.array([0.0, 0.3 if side == "left" else -0.3, 1.0])  # up and outwards
            for total in (5, 10):
                rig.move_tcp(side, direction / np.linalg.norm(direction) * (total - moved) / 100)
                moved = total
                rig.run(0.5)  # the servos settle under gravity
                _record(rig, truth, side, rows[total], raw[total], turned[total], turned_fk)
        assert len([u for u in rig.updates if u[1]]) == fixes_before  # no marker seen while out of view
        backend.close()
    print(f"\nhand out of view, orientation from {orientation}{', arms calibrated' if arms_calibrated else ''}"
          "   estimate error [mm]   orientation [deg]"
          f"   {'calibrated' if arms_calibrated else 'nominal'} FK error [mm]  (5 seeds x 2 hands)")
    for total in (0, 5, 10):
        e, r, a = np.array(rows[total]), np.array(raw[total]), np.array(turned[total])
        print(f"  {total:>2} cm   median {np.median(e):5.2f}  max {e.max():5.2f}   median {np.median(a):4.2f}"
              f"  max {a.max():4.2f}     median {np.median(r):5.1f}  max {r.max():5.1f}")
    assert np.median(rows[10]) <= 6.0
    if arms_calibrated:  # FK follows the arm now, to what its calibration saw; the fused estimate carries the
        # fix's own view error along: issue 14's bound, at most 3 mm after 10 cm (2.01 mm measured)
        assert max(np.median(raw[5]), np.median(raw[10])) <= 3.0
        assert max(rows[10]) <= 3.0
    else:
        assert np.median(rows[5]) <= 3.0
        assert np.median(raw[5]) > 3 * np.median(rows[5])  # the fix matters: raw kinematics are far worse
    model = "calibrated" if arms_calibrated else "nominal"
    print(f"  {model} FK's orientation: median {np.median(turned_fk):4.2f} deg, max {max(turned_fk):4.2f}")
    if orientation == "vision" and not arms_calibrated:  # the balls, mounting errors and all, against FK's (2.9 deg)
        assert np.median(turned[0] + turned[5] + turned[10]) <= 0.7 * np.median(turned_fk)


def test_no_marker_goes_to_the_wrong_hand(profile: RobotProfile, nominal: NominalModel) -> None:
    """Hands 10 cm apart; the gaze swings so that markers enter and leave the view."""
    backend = SimBackend(settings(seed=21), profile)
    truth = SimTruth(backend)
    rig = Rig(backend, nominal)
    rig.run(0.5)
    state = nominal.state(backend.read().q)
    for side in SIDES:  # bring the TCPs to 5 cm either side of the middle
        target = state.T_world(profile.arms[side].tcp_frame)[:3, 3]
        rig.move_tcp(side, np.array([0.05, (0.05 if side == "left" else -0.05) - target[1], 0.0]), speed=0.1)
    wrong = allocated = 0
    T_K_W = truth.T_kitchen_platform()
    for k in range(12):
        rig.look_at(np.array([0.55, 0.25 * (-1) ** k, 1.0]))
        for _ in range(40):
            reading = backend.read()
            frame = reading.stereo
            if frame is not None and frame.sequence != rig._last_frame:
                percept = rig.perception.perceive(frame)
                update = rig.estimator.visual_update(percept, rig.nominal.state(frame.q_capture))
                rig._last_frame = frame.sequence
                true = {s: np.linalg.solve(T_K_W, np.r_[truth.marker_position(s), 1])[:3] for s in SIDES}
                for side, index in update.allocation.assigned.items():
                    position = percept.markers[index].position
                    other: Side = "right" if side == "left" else "left"
                    allocated += 1
                    wrong += int(np.linalg.norm(position - true[other]) < np.linalg.norm(position - true[side]))
            rig.tick()
    backend.close()
    print(f"\n{allocated} allocations with hands 10 cm apart, {wrong} to the wrong hand")
    assert allocated >= 20
    assert wrong == 0


def test_a_moving_object_hidden_for_half_a_second_is_predicted(profile: RobotProfile, nominal: NominalModel) -> None:
    """A person slides the cup along the counter at 5 cm/s; then frames stop coming for 0.5 s."""
    backend = SimBackend(settings(seed=22, **{"scene.objects": {"cup": {"position": [0.75, 0.12]}}}), profile)
    truth, operator = SimTruth(backend), SimOperator(backend)
    rig = Rig(backend, nominal)
    rig.look_at(np.array([0.75, 0.06, 0.95]))  # the stretch the cup slides along
    rig.run(0.6)
    T = truth.T_kitchen_object("cup").copy()
    velocity = np.array([0.0, -0.05, 0.0])
    tracker = rig.estimator.objects["cup"]
    dt = backend.control_period
    hidden_from = backend.time + 1.5
    errors = []
    while backend.time < hidden_from + 0.5:
        T[:3, 3] += velocity * dt
        operator.place_object("cup", T)
        reading = backend.read()
        frame = reading.stereo
        if frame is not None and frame.sequence != rig._last_frame and frame.capture_time < hidden_from:
            rig._last_frame = frame.sequence
            observation = rig.perception.perceive(frame, objects=["cup"]).objects.get("cup")
            if observation is not None:
                tracker.observe(observation, frame.capture_time)
        backend.send(Command.zero(profile))
        backend.step()
    estimate = tracker.estimate(backend.time)
    assert estimate is not None
    T_K_W = truth.T_kitchen_platform()
    true = np.linalg.solve(T_K_W, np.r_[truth.T_kitchen_object("cup")[:3, 3], 1])[:3]
    error = float(np.linalg.norm(estimate.position - true))
    errors.append(error)
    print(f"\ncup at 5 cm/s, hidden {estimate.age:.2f} s: prediction error {error * 1e3:.1f} mm, "
          f"velocity estimate {np.round(estimate.velocity * 1000, 2)} mm/s")
    assert estimate.age >= 0.5
    assert error <= 0.01
    backend.close()


def test_a_still_object_does_not_drift() -> None:
    tracker = ObjectTracker("cup", EstimationSettings())
    rng = np.random.default_rng(5)
    for k in range(20):
        T = np.eye(4)
        T[:3, 3] = [0.8, 0.1, 0.9] + rng.normal(0, 0.001, 3)
        tracker.observe(ObjectObservation("cup", T, quality=0.9), k / 30)
    estimate = tracker.estimate(20 / 30 + 2.0)
    assert estimate is not None
    assert np.linalg.norm(estimate.position - [0.8, 0.1, 0.9]) < 0.002
    assert np.all(estimate.velocity == 0.0)


def test_a_few_noisy_sightings_do_not_make_an_object_move() -> None:
    """Three sightings 33 ms apart, one 17 mm off (a far, badly lit wok): no velocity to extrapolate.

    This is what a large-gap robot met at 1.5 m before velocities had to be significant: the track then
    drifted 20 cm in two seconds, out of view, and the robot drove to the wrong place.
    """
    tracker = ObjectTracker("wok", EstimationSettings())
    offsets = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.001], [-0.016, -0.003, -0.006])
    for k, offset in enumerate(offsets):
        T = np.eye(4)
        T[:3, 3] = np.array([1.6, 0.0, 0.95]) + offset
        tracker.observe(ObjectObservation("wok", T, quality=0.9), k / 30)
    estimate = tracker.estimate(2 / 30 + 2.0)
    assert estimate is not None
    assert np.all(estimate.velocity == 0.0)
    assert np.linalg.norm(estimate.position - [1.6, 0.0, 0.95]) < 0.01  # the mean of what was seen


def test_a_steadily_moving_object_gets_its_velocity() -> None:
    """The oracle: 12 sightings over 0.4 s of a pose moving at 4 cm/s with 1 mm noise."""
    tracker = ObjectTracker("cup", EstimationSettings())
    rng = np.random.default_rng(9)
    velocity = np.array([0.04, 0.0, 0.0])
    for k in range(12):
        T = np.eye(4)
        T[:3, 3] = np.array([0.8, 0.1, 0.9]) + velocity * k / 30 + rng.normal(0, 0.001, 3)
        tracker.observe(ObjectObservation("cup", T, quality=0.9), k / 30)
    estimate = tracker.estimate(11 / 30)
    assert estimate is not None
    assert np.linalg.norm(estimate.velocity - velocity) < 0.01


def test_a_jump_between_two_fits_is_not_a_velocity() -> None:
    """Oracle: the wok stands. 10 views 6 mm from it, then 6 views 24 mm from it (the fits of a wok seen by one
    handle changed their mind, PR2's seed 59182), 0.3 mm noise: a line through them reads 3-4 cm/s, but two levels
    explain them better. No velocity, so nothing to extrapolate away; a steady 4 cm/s stays a velocity."""
    tracker = ObjectTracker("wok", EstimationSettings())
    rng = np.random.default_rng(3)
    for k in range(16):
        T = np.eye(4)
        T[:3, 3] = np.array([0.6, 0.2, 0.97]) + ([0.006, 0.0, 0.0] if k < 10 else [-0.012, -0.004, 0.017])
        T[:3, 3] += rng.normal(0, 0.0003, 3)
        tracker.observe(ObjectObservation("wok", T, quality=0.9), k / 30)
    estimate = tracker.estimate(15 / 30)
    assert estimate is not None and np.all(estimate.velocity == 0.0)
    assert np.linalg.norm(tracker.estimate(15 / 30 + 1.5).position - estimate.position) < 1e-12


def _wok_view(offset: tuple[float, float, float], quality: float = 0.9) -> ObjectObservation:
    """A wok seen at (0.6, 0, 0.97) + ``offset`` [m], with its two handles 0.2 m to either side."""
    T = np.eye(4)
    T[:3, 3] = np.array([0.6, 0.0, 0.97]) + offset
    handles = {"handle_left": T[:3, 3] + [0.0, 0.2, 0.0], "handle_right": T[:3, 3] + [0.0, -0.2, 0.0]}
    return ObjectObservation("wok", T, handles, quality=quality)


def test_a_view_a_hand_may_hide_moves_no_track_but_counts_as_a_sighting() -> None:
    """After 10 clear views: hidden views 18 mm off (a jaw over a handle's tip, as PR2's) leave the pose where it
    was, keep the track fresh (though not located anew) and raise no contradiction; hidden views 6 cm off are
    contradictions that no clear view turns into a restart; a clear view in the gate moves the track again."""
    settings = EstimationSettings()
    tracker = ObjectTracker("wok", settings)
    for k in range(10):
        assert tracker.observe(_wok_view((0.0, 0.0, 0.0)), k / 30)
    for k in range(10, 40):
        assert not tracker.observe(_wok_view((-0.012, -0.006, 0.012)), k / 30, hidden=True)
    estimate = tracker.estimate(40 / 30)
    assert estimate is not None
    assert np.linalg.norm(estimate.position - [0.6, 0.0, 0.97]) < 1e-9
    assert estimate.age < 0.04 and estimate.misses == 0 and estimate.contradictions == 0
    assert estimate.localized == pytest.approx(9 / 30)  # the last clear view
    assert set(estimate.parts) == {"handle_left", "handle_right"}
    assert np.allclose(estimate.parts["handle_left"], [0.6, 0.2, 0.97])
    far = 2 * settings.outlier_run
    for k in range(40, 40 + far):
        assert not tracker.observe(_wok_view((0.06, 0.0, 0.0)), k / 30, hidden=True)
    assert not tracker.observe(_wok_view((0.06, 0.0, 0.0)), (40 + far) / 30)  # clear, there too: one outlier
    estimate = tracker.estimate((40 + far) / 30)
    assert estimate is not None and estimate.contradictions == far + 1
    assert np.linalg.norm(estimate.position - [0.6, 0.0, 0.97]) < 1e-9
    assert tracker.observe(_wok_view((0.01, 0.0, 0.0)), 3.0)  # a clear view within the gate is used again
    estimate = tracker.estimate(3.0)
    assert estimate is not None and estimate.contradictions == 0 and estimate.position[0] > 0.6


def test_a_hidden_view_tells_a_stale_track_nothing() -> None:
    """Last seen 2.2 s ago (beyond max_prediction_s): a hidden view far off neither refreshes the track nor
    contradicts it."""
    tracker = ObjectTracker("wok", EstimationSettings())
    for k in range(10):
        tracker.observe(_wok_view((0.0, 0.0, 0.0)), k / 30)
    tracker.observe(_wok_view((0.10, 0.0, 0.0)), 2.5, hidden=True)
    estimate = tracker.estimate(2.5)
    assert estimate is not None
    assert estimate.age == pytest.approx(2.5 - 9 / 30) and estimate.contradictions == 0


def test_a_hand_near_a_part_hides_the_object_unless_it_carries_it(profile: RobotProfile,
                                                                    nominal: NominalModel) -> None:
    """The estimator's judgement, from the hands' estimates and the track's parts (oracle: distances computed
    here): hidden within ``occlusion_radius`` of either handle, not beyond it, not when the object is carried."""
    from dualservo.estimation import StateEstimator

    estimator = StateEstimator(nominal, EstimationSettings(), ["wok"])
    state = nominal.state(profile.posture("ready"))
    hands = {side: state.T_world(profile.arms[side].tcp_frame)[:3, 3] for side in SIDES}
    radius = EstimationSettings().occlusion_radius
    for gap, hidden in ((0.5 * radius, True), (1.5 * radius, False)):
        estimator.forget("wok")
        T = np.eye(4)
        T[:3, 3] = hands["left"] + [gap, -0.2, 0.0]  # the left handle `gap` ahead of the left hand
        handles = {"handle_left": T[:3, 3] + [0.0, 0.2, 0.0], "handle_right": T[:3, 3] + [0.0, -0.2, 0.0]}
        assert min(np.linalg.norm(hands[side] - p) for side in SIDES for p in handles.values()) == pytest.approx(gap)
        estimator.objects["wok"].observe(ObjectObservation("wok", T, handles, quality=0.9), 0.0)
        positions = [hands[side] for side in SIDES]
        assert estimator._hidden(estimator.objects["wok"], positions, 0.0, ()) is hidden
        assert estimator._hidden(estimator.objects["wok"], positions, 0.0, ("wok",)) is False


def test_a_rigid_fit_recovers_the_motion_of_the_balls() -> None:
    """Oracle: the rigid motion that made the points. Exact points give it back; one ball 2 mm off shows in the
    RMS residual."""
    from scipy.spatial.transform import Rotation

    from dualservo.estimation.hand import fit_rigid

    rng = np.random.default_rng(14)
    body = np.array([[0.085, 0.0, 0.057], [0.015, 0.04, 0.057], [0.015, -0.04, 0.057]])
    for _ in range(20):
        R = Rotation.random(random_state=rng).as_matrix()
        p = rng.uniform(-1.0, 1.0, 3)
        R_fit, p_fit, rms = fit_rigid(body, body @ R.T + p)
        assert np.allclose(R_fit, R, atol=1e-9) and np.allclose(p_fit, p, atol=1e-9) and rms < 1e-9
    seen = body @ R.T + p
    seen[1] += [0.002, 0.0, 0.0]
    assert 0.0005 < fit_rigid(body, seen)[2] < 0.002


def _fix_seen_at(hand: HandEstimator, capture: KinematicState, rotvec: list[float]) -> np.ndarray:
    """Fix ``hand`` with its balls where a hand at a known pose T_vis would show them: FK's pose at
    ``capture`` turned by ``rotvec`` and moved a few millimetres. Returns T_vis."""
    from scipy.spatial.transform import Rotation

    T_kin = capture.T_world(hand.tcp_frame)
    T_vis = np.eye(4)
    T_vis[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix() @ T_kin[:3, :3]
    T_vis[:3, 3] = T_kin[:3, 3] + [0.004, -0.006, 0.003]
    balls = hand.markers_tcp @ T_vis[:3, :3].T + T_vis[:3, 3]
    hand.fix(capture, 1.0, balls[0], balls[1:])
    return T_vis


def test_eq_1_2_on_se3_take_the_visual_pose_and_turn_the_motion_since(profile: RobotProfile,
                                                                       nominal: NominalModel) -> None:
    """Oracle: dT T_kin computed by hand. The balls are put where a hand at a known pose T_vis would show them;
    at the capture the estimate is T_vis, and after the arm moves, dT = T_vis T_kin(q_fix)^-1 times the new FK
    pose (one fix: nothing averaged)."""
    from dualservo.estimation.hand import HandEstimator

    hand = HandEstimator(nominal, "right", EstimationSettings())
    q = profile.posture("ready")
    capture = nominal.state(q)
    T_kin = capture.T_world(profile.arms["right"].tcp_frame)
    T_vis = _fix_seen_at(hand, capture, [0.02, -0.03, 0.04])
    assert hand.fit_rms is not None and hand.fit_rms < 1e-9
    assert np.allclose(hand.estimate(capture).T_world_tcp, T_vis, atol=1e-9)
    moved = q.copy()
    moved[profile.index(profile.arms["right"].joints)] += np.radians([5.0, -4.0, 3.0, 6.0, -2.0, 4.0, 3.0])
    now = nominal.state(moved)
    expected = T_vis @ np.linalg.inv(T_kin) @ now.T_world(profile.arms["right"].tcp_frame)
    estimate = hand.estimate(now)
    assert estimate.oriented
    assert np.allclose(estimate.T_world_tcp, expected, atol=1e-9)
    # the marker alone, with no balls: the position fix turns the marker-to-TCP offset by the estimated orientation
    hand.fix(now, 2.0, estimate.T_world_tcp[:3, :3] @ hand.markers_tcp[0] + estimate.T_world_tcp[:3, 3])
    assert np.allclose(hand.estimate(now).T_world_tcp, expected, atol=1e-9)


def test_the_rotation_offset_turns_the_arm_not_the_platforms_drive(profile: RobotProfile,
                                                                   nominal: NominalModel) -> None:
    """Oracle: the hand carried rigidly by the platform. After a fix with a rotation offset, the platform drives
    1.2 m and 0.4 m aside with the arm still: the hand is where the platform's motion takes the visual pose, its
    orientation exactly, its position to within the turn of the position offset (eq. 1's offset is in world axes,
    the paper's way: no more than |offset| * 2 sin(yaw / 2)). Turned in world axes, the drive put 2-3 deg of
    offset 4-6 cm off."""
    from dualservo.estimation.hand import HandEstimator

    hand = HandEstimator(nominal, "left", EstimationSettings())
    base = profile.base_frame
    platform = profile.index(profile.platform.joints)
    q = profile.posture("ready")
    q[platform] += [0.3, -0.2, np.radians(35.0)]  # the fix itself taken with the platform turned
    capture = nominal.state(q)
    T_vis = _fix_seen_at(hand, capture, [0.03, -0.02, 0.04])
    assert np.allclose(hand.estimate(capture).T_world_tcp, T_vis, atol=1e-9)  # at the fix: the visual pose
    for yaw in (0.0, 20.0):
        driven = q.copy()
        driven[platform] += [1.2, 0.4, np.radians(yaw)]
        now = nominal.state(driven)
        carried = now.T_world(base) @ np.linalg.inv(capture.T_world(base)) @ T_vis
        estimate = hand.estimate(now).T_world_tcp
        assert np.allclose(estimate[:3, :3], carried[:3, :3], atol=1e-9)
        bound = float(np.linalg.norm(hand.offset)) * 2 * np.sin(np.radians(yaw) / 2) + 1e-9
        assert np.linalg.norm(estimate[:3, 3] - carried[:3, 3]) <= bound


@pytest.mark.parametrize("balls", ["ideal", "calibrated"])
def test_the_hands_orientation_from_its_balls_against_truth(profile: RobotProfile, nominal: NominalModel,
                                                            balls: str) -> None:
    """Vision alone: each frame's rigid fit of a hand's three balls against the true TCP orientation, the hands
    where they start and then moved 20 cm forwards (0.44-0.54 m from the eyes). ``ideal``: the balls where the
    description puts them (``marker_offset_mm = 0``); ``calibrated``: the default gap's 1 mm mounting errors, the
    arms calibrated first (`dualservo calibrate arms`), so that the fit uses the balls where the calibration
    found them. Issue 14's bounds: median <= 0.5 deg, max <= 1.5 deg; calibrated 0.38 / 1.01 deg (1.35 deg median
    uncalibrated; 0.66 deg calibrated from the balls alone, until the wrist sensors' reading of the hand's weight
    went into the calibration: a turn of the balls about the last joint's axis is to the eyes that joint's offset,
    the weight turns with the joint)."""
    from dualservo.estimation.hand import fit_rigid

    errors, depths = [], []
    for seed in range(2):
        gap = {"sim.gap.marker_offset_mm": 0.0} if balls == "ideal" else {}
        backend = SimBackend(settings(seed=seed, **{"perception.hand_orientation": "vision", **gap}), profile)
        truth = SimTruth(backend)
        rig = Rig(backend, _calibrated(nominal, seed) if balls == "calibrated" else nominal)
        for side in SIDES:
            rig.move_tcp(side, np.array([0.0, -0.04 if side == "left" else 0.04, 0.0]))
        for forward in (0.0, 0.2):
            if forward:
                for side in SIDES:
                    rig.move_tcp(side, np.array([forward, 0.0, 0.05]))
            state = nominal.state(backend.read().q)
            markers = [state.T_world(profile.arms[s].marker_frame)[:3, 3] for s in SIDES]
            rig.look_at(np.mean(markers, axis=0) + [0.1, 0.0, -0.05])
            rig.run(1.0)
            for _ in range(3):  # frames perceived as the controller perceives them (the capture's readings fitted)
                percept = rig.next_percept()
                for side in SIDES:
                    hand = rig.estimator.hands[side]
                    true_balls = [truth.T_platform(f)[:3, 3]
                                  for f in profile.arms[side].marker_frames]
                    seen = [min((m.position for m in percept.markers if m.colour == k),
                                key=lambda p, t=ball: float(np.linalg.norm(p - t)), default=None)
                            for k, ball in enumerate(true_balls)]
                    assert all(s is not None and np.linalg.norm(s - t) < 0.01
                               for s, t in zip(seen, true_balls, strict=True))
                    R_visual = fit_rigid(hand.markers_tcp, np.array(seen))[0]
                    R_true = truth.T_platform(profile.arms[side].tcp_frame)[:3, :3]  # W: the platform at start
                    errors.append(np.degrees(rotation_angle(R_visual, R_true)))
                    depths.append(float(percept.stereo.left.to_camera(true_balls[0])[0, 2]))
        backend.close()
    e = np.array(errors)
    print(f"\nhand orientation from its balls ({balls}), {e.size} views at {min(depths):.2f}-{max(depths):.2f} m: "
          f"median {np.median(e):.2f} deg, p90 {np.percentile(e, 90):.2f}, max {e.max():.2f}")
    assert np.median(e) <= 0.5
    assert e.max() <= 1.5
