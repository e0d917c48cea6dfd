"""Injected faults (sim/faults.py): each acts where it should, in its window only, against the same run without it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from dualservo.errors import SettingsError
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.robot import SIDES, Command, RobotProfile, load_profile
from dualservo.settings import load_settings
from dualservo.sim import SimBackend, SimTruth

WOK_LAYOUT = SCENARIOS["wok"].teaching_scene(load_profile("armar3"))  # the robot before the counter


def _backend(profile: RobotProfile, *faults: dict, seed: int = 5, **overrides: object) -> SimBackend:
    return SimBackend(load_settings(overrides={**WOK_LAYOUT, "seed": seed, "sim.faults": list(faults), **overrides}),
                      profile)


def _inside(time: float, start: float, end: float) -> bool:
    """In a fault's window [start, end), robot time read to a nanosecond."""
    return start - 1e-9 <= time < end - 1e-9


def _hold(backend: SimBackend, seconds: float, command: Command | None = None) -> list:
    """Readings of each tick, holding ``command`` (default still)."""
    hold = command if command is not None else Command.zero(backend.profile)
    readings = []
    for _ in range(int(round(seconds / backend.control_period))):
        backend.send(hold)
        backend.step()
        readings.append(backend.read())
    return readings


def test_encoder_faults_change_the_reading_of_their_joint_in_their_window_only(profile: RobotProfile) -> None:
    jump = {"kind": "encoder_jump", "start_s": 0.2, "duration_s": 0.1, "target": "elbow_l", "magnitude": 10.0}
    nan = {"kind": "encoder_nan", "start_s": 0.4, "duration_s": 0.05, "target": "wrist_1_r"}
    with _backend(profile, jump, nan) as faulty, _backend(profile) as clean:
        elbow, wrist = profile.index(["elbow_l"])[0], profile.index(["wrist_1_r"])[0]
        for a, b in zip(_hold(faulty, 0.6), _hold(clean, 0.6), strict=True):
            difference = a.q - b.q
            if _inside(a.time, 0.2, 0.3):
                assert difference[elbow] == pytest.approx(np.radians(10.0), abs=1e-12)
            if _inside(a.time, 0.4, 0.45):
                assert np.isnan(a.q[wrist]) and np.isfinite(np.delete(a.q, wrist)).all()
                continue
            others = np.delete(difference, elbow) if _inside(a.time, 0.2, 0.3) else difference
            np.testing.assert_array_equal(others, 0.0)


def test_a_wrench_spike_adds_its_force_and_a_nan_reads_nan(profile: RobotProfile) -> None:
    spike = {"kind": "wrench_spike", "start_s": 0.1, "duration_s": 0.05, "target": "right", "magnitude": 40.0,
             "direction": [0, 0, 2]}
    nan = {"kind": "wrench_nan", "start_s": 0.3, "duration_s": 0.05, "target": "left"}
    with _backend(profile, spike, nan) as faulty, _backend(profile) as clean:
        seen = {"spike": 0, "nan": 0}
        for a, b in zip(_hold(faulty, 0.5), _hold(clean, 0.5), strict=True):
            extra = a.wrenches["right"].force - b.wrenches["right"].force
            if _inside(a.time, 0.1, 0.15):
                np.testing.assert_allclose(extra, [0.0, 0.0, 40.0], atol=1e-9)
                seen["spike"] += 1
            else:
                np.testing.assert_allclose(extra, 0.0, atol=1e-9)
            if _inside(a.time, 0.3, 0.35):
                assert np.isnan(a.wrenches["left"].force).all()
                seen["nan"] += 1
            else:
                assert np.isfinite(a.wrenches["left"].force).all()
        assert seen == {"spike": 5, "nan": 5}


def test_dropped_frames_never_arrive_and_a_latency_spike_holds_the_stream(profile: RobotProfile) -> None:
    drop = {"kind": "drop_frames", "start_s": 0.2, "duration_s": 0.2}
    late = {"kind": "latency_spike", "start_s": 0.6, "duration_s": 0.05, "magnitude": 0.2}
    with _backend(profile, drop, late) as sim:
        latency = sim.gap.parameters.camera_latency_s
        arrivals: dict[int, tuple[float, float]] = {}
        for reading in _hold(sim, 1.2):
            frame = reading.stereo
            if frame is not None and frame.sequence not in arrivals:
                arrivals[frame.sequence] = (frame.capture_time, reading.time)
        captures = [c for c, _ in arrivals.values()]
        assert not any(0.2 <= c < 0.4 - 1e-9 for c in captures)  # none of the dropped ones
        assert sum(1 for c in captures if 0.4 <= c < 0.6) >= 5  # the stream came back
        lag = {c: t - c for c, t in arrivals.values()}
        spiked = [c for c in captures if _inside(c, 0.6, 0.65)]
        assert spiked and all(lag[c] >= latency + 0.2 - 1e-9 for c in spiked)
        order = sorted(arrivals)
        assert [arrivals[s][1] for s in order] == sorted(arrivals[s][1] for s in order)  # in order
        assert any(lag[c] <= latency + 0.05 for c in captures if c > 1.0)  # and back to normal


def test_frozen_frames_bring_the_last_images_before_the_fault(profile: RobotProfile) -> None:
    freeze = {"kind": "freeze_frames", "start_s": 0.3, "duration_s": 0.2}
    head = np.zeros(len(profile.head.joints))
    head[0] = 0.2  # the neck turns: real frames differ
    zero = Command.zero(profile)
    turning = Command(arms=zero.arms, head=head, hip=zero.hip, platform_twist=zero.platform_twist, hands=zero.hands)
    with _backend(profile, freeze) as sim:
        frames = {}
        for reading in _hold(sim, 0.8, turning):
            if reading.stereo is not None:
                frames[reading.stereo.sequence] = reading.stereo
        before = [f for f in frames.values() if f.capture_time < 0.3 - 1e-9][-1]
        frozen = [f for f in frames.values() if _inside(f.capture_time, 0.3, 0.5)]
        after = [f for f in frames.values() if f.capture_time >= 0.5 - 1e-9]
        assert len(frozen) >= 5
        for f in frozen:
            np.testing.assert_array_equal(f.left, before.left)
            np.testing.assert_array_equal(f.right, before.right)
        assert not np.array_equal(after[-1].left, before.left)


def test_an_occluded_marker_is_missing_from_the_images_and_nothing_else_is(profile: RobotProfile) -> None:
    hide = {"kind": "occlude_marker", "start_s": 0.0, "duration_s": 5.0, "target": "left"}
    quiet = {"sim.gap.image_noise": 0.0, "scene.robot.posture": "ready"}  # the hands in view
    with _backend(profile, hide, **quiet) as faulty, _backend(profile, **quiet) as clean:
        a, b = _hold(faulty, 0.3)[-1].stereo, _hold(clean, 0.3)[-1].stereo
        assert a is not None and b is not None and a.sequence == b.sequence
        for side in SIDES:
            changed = np.any(a.image(side) != b.image(side), axis=2)
            hsv = cv2.cvtColor(b.image(side), cv2.COLOR_RGB2HSV)
            red = ((hsv[..., 0] <= 7) | (hsv[..., 0] >= 173)) & (hsv[..., 1] >= 110) & (hsv[..., 2] >= 50)
            assert changed.sum() >= 20, "the left marker is in view in this layout"
            assert (changed & red).sum() / changed.sum() >= 0.8  # what went missing is the red marker


def test_a_stuck_motor_does_not_move_and_a_push_moves_the_hand(profile: RobotProfile) -> None:
    stuck = {"kind": "joint_stuck", "start_s": 0.0, "duration_s": 0.5, "target": "elbow_r"}
    push = {"kind": "push", "start_s": 0.0, "duration_s": 0.5, "target": "left", "magnitude": 30.0,
            "direction": [0, 1, 0]}
    command = Command.zero(profile)
    arm = np.zeros(len(profile.arms["right"].joints))
    arm[list(profile.arms["right"].joints).index("elbow_r")] = 0.3  # [rad/s]
    moving = Command(arms={"left": command.arms["left"], "right": arm}, head=command.head, hip=command.hip,
                     platform_twist=command.platform_twist, hands=command.hands)
    elbow = profile.index(["elbow_r"])[0]
    with _backend(profile, stuck, push, **{"sim.gap.encoder_noise_deg": 0.0}) as faulty, \
            _backend(profile, **{"sim.gap.encoder_noise_deg": 0.0}) as clean:
        start = faulty.read().q[elbow]
        pushed, still = SimTruth(faulty), SimTruth(clean)
        left0 = pushed.T_kitchen_tcp("left")[:3, 3]
        readings = _hold(faulty, 0.5, moving)
        _hold(clean, 0.5, moving)
        assert readings[-1].q[elbow] == pytest.approx(start, abs=1e-12)
        moved = pushed.T_kitchen_tcp("left")[:3, 3] - left0
        unpushed = still.T_kitchen_tcp("left")[:3, 3] - left0
        assert moved[1] - unpushed[1] > 0.005  # [m] along the push, against the arm's stiffness
        later = _hold(faulty, 0.3, moving)
        assert later[-1].q[elbow] - start == pytest.approx(0.3 * 0.3, abs=0.011)  # it moves again


def test_an_object_is_moved_and_taken_away_at_the_fault_s_start(profile: RobotProfile) -> None:
    move = {"kind": "move_object", "start_s": 0.1, "target": "wok", "magnitude": 0.03, "direction": [0, 1, 0]}
    with _backend(profile, move) as sim:
        truth = SimTruth(sim)
        before = truth.T_kitchen_object("wok")[:3, 3]
        _hold(sim, 0.5)
        np.testing.assert_allclose(truth.T_kitchen_object("wok")[:3, 3] - before, [0.0, 0.03, 0.0], atol=0.003)
    remove = {"kind": "remove_object", "start_s": 0.1, "target": "wok"}
    with _backend(profile, remove) as sim:
        _hold(sim, 0.3)
        assert np.linalg.norm(SimTruth(sim).T_kitchen_object("wok")[:2, 3]) > 5.0


def test_a_slow_period_lengthens_the_control_ticks_in_its_window(profile: RobotProfile) -> None:
    slow = {"kind": "slow_period", "start_s": 0.1, "duration_s": 0.1, "magnitude": 0.02}
    with _backend(profile, slow) as sim:
        times = [r.time for r in _hold(sim, 0.4)]
        periods = np.diff([0.0, *times])
        assert max(periods) == pytest.approx(0.03, abs=1e-9)
        assert min(periods) == pytest.approx(0.01, abs=1e-9)
        assert sum(1 for p in periods if p > 0.02) == pytest.approx(4, abs=1)  # about 0.1 s of 30 ms ticks


@pytest.mark.parametrize("fault, words", [
    ({"kind": "encoder_nan", "start_s": 1.0, "target": "knee"}, "unknown joint 'knee'"),
    ({"kind": "push", "start_s": 1.0, "target": "kettle", "magnitude": 5.0}, "no object 'kettle'"),
    ({"kind": "occlude_marker", "start_s": 1.0, "target": "middle"}, "unknown hand 'middle'"),
    ({"kind": "drop_frames", "start_s": float("nan")}, "sim.faults.0.start_s|start_s"),
    ({"kind": "teleport", "start_s": 1.0}, "valid choices: drop_frames"),
])
def test_a_bad_fault_is_named_when_the_simulator_is_built(profile: RobotProfile, fault: dict, words: str) -> None:
    with pytest.raises(SettingsError, match=words):
        _backend(profile, fault).close()


def test_a_fault_timed_from_a_phase_starts_when_the_robot_enters_it_and_only_the_first_time(
        profile: RobotProfile) -> None:
    """Oracle: the same NaN encoder timed in robot time, at the moment the phase came."""
    timed = {"kind": "encoder_nan", "after": "approach", "start_s": 0.1, "duration_s": 0.05, "target": "elbow_l"}
    elbow = profile.index(["elbow_l"])[0]
    with _backend(profile, timed) as faulty:
        for reading in _hold(faulty, 0.3):  # no phase told yet: no fault
            assert np.isfinite(reading.q).all()
        (_, start, end), = faulty.faults.windows()
        assert np.isinf(start) and np.isinf(end)
        began = faulty.time
        faulty.faults.phase("grasp", began)  # another phase: nothing
        faulty.faults.phase("approach", began)
        (_, start, end), = faulty.faults.windows()
        assert (start, end) == pytest.approx((began + 0.1, began + 0.15), abs=1e-12)
        nan_times = []
        for reading in _hold(faulty, 0.5):
            faulty.faults.phase("approach", reading.time)  # entered again later: the window stays
            if np.isnan(reading.q[elbow]):
                nan_times.append(reading.time)
            else:
                assert not _inside(reading.time, start, end)
        assert nan_times and all(_inside(t, start, end) for t in nan_times)
        assert faulty.faults.windows()[0][1] == pytest.approx(began + 0.1, abs=1e-12)


def test_process_faults_fall_due_in_their_windows_and_need_the_perceiving_process(profile: RobotProfile) -> None:
    """A crash is due from its start on (the process stays dead), a hang inside its window only; with perception
    inline there is no process to upset, which is named when the run is built."""
    from dualservo.experiments.runner import prepare

    crash = {"kind": "perception_crash", "start_s": 0.2}
    hang = {"kind": "perception_hang", "start_s": 0.1, "duration_s": 0.2}
    with _backend(profile, crash, hang) as sim:
        due = {round(t, 2): sim.faults.process_faults(t) for t in (0.05, 0.1, 0.2, 0.29, 0.3, 5.0)}
    assert due == {0.05: frozenset(), 0.1: {"perception_hang"}, 0.2: {"perception_hang", "perception_crash"},
                   0.29: {"perception_hang", "perception_crash"}, 0.3: {"perception_crash"},
                   5.0: {"perception_crash"}}
    inline = load_settings(overrides={**WOK_LAYOUT, "perception.worker": "inline", "sim.faults": [crash]},
                           defaults=SCENARIOS["wok"].scene())
    with pytest.raises(SettingsError, match="needs the perceiving process"):
        prepare(SCENARIOS["wok"], inline)


@pytest.mark.slow
def test_the_fault_suite_in_brief_recovers_from_what_ends_and_stops_safely_on_what_does_not() -> None:
    """Four cases of `dualservo faults` (the CI's reduced form): a NaN encoder for 50 ms (the run still
    succeeds), a frozen camera (a safe stop that says why), a push that goes on (the hand gives way, then a
    safe stop) and the perceiving process killed (a safe stop that says why); in all, every tick within the
    limits."""
    from dualservo.evaluation.faults import run_case, select

    rows = {row["case"]: row for row in map(run_case, select(["encoder_nan_short", "frames_frozen",
                                                                 "push_hand_long", "perception_crash"]))}
    crashed = rows["perception_crash"]
    assert crashed["outcome"] == "safe stop" and "perception failed" in crashed["reason"]
    assert crashed["time_to_detect_s"] <= 0.5  # at the next percept it owed (0.15 s in the suite's run)
    assert rows["encoder_nan_short"]["outcome"] == "success"
    assert rows["encoder_nan_short"]["time_to_detect_s"] == pytest.approx(0.0, abs=0.011)
    frozen = rows["frames_frozen"]
    assert frozen["outcome"] == "safe stop" and "no fresh stereo frame" in frozen["reason"]
    # the frame timeout at the least; frames the gaze gate turns away are not looked at, so a frozen stream is
    # noticed once the gaze is steady (0.98 s in the suite's run)
    assert 0.3 <= frozen["time_to_detect_s"] <= 1.5
    pushed = rows["push_hand_long"]
    assert pushed["outcome"] == "safe stop" and "left hand pushed" in pushed["reason"]
    assert pushed["gave_way_mm"] >= 50.0
    for row in rows.values():
        assert row["passed"], (row["case"], row["problems"])
        assert row["position_clips"] == 0 and row["nan_commands"] == 0 and row["max_command_ratio"] <= 1.0 + 1e-9
