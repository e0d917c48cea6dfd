"""The robot boundary: what the backend gives and takes, at which rates."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from dualservo.errors import CommandError
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.robot import SIDES, Command, RobotProfile
from dualservo.settings import load_settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.objects import cylinder_mesh
from dualservo.sim.rendering import Renderer
from dualservo.sim.world import CAMERAS
from tests.conftest import OPEN_FLOOR, settings


@pytest.fixture(scope="module")
def backend(profile: RobotProfile) -> SimBackend:
    return SimBackend(settings(seed=3), profile)


def test_a_reading_has_encoders_wrenches_and_time(backend: SimBackend) -> None:
    reading = backend.read()
    assert reading.q.shape == (backend.profile.nq,)
    assert not reading.q.flags.writeable
    for side in SIDES:
        assert reading.wrenches[side].vector.shape == (6,)
    # The hand hangs from the wrist: the sensor carries its weight (about 0.65 kg of hand).
    assert 4.0 < np.linalg.norm(reading.wrenches["left"].force) < 9.0


def test_frames_arrive_at_the_camera_rate_after_the_latency(profile: RobotProfile) -> None:
    sim = SimBackend(settings(seed=1), profile)
    latency = sim.gap.parameters.camera_latency_s
    captures, lags = set(), []
    for _ in range(100):  # 1 s
        sim.send(Command.zero(profile))
        sim.step()
        reading = sim.read()
        if reading.stereo is not None:
            captures.add(reading.stereo.capture_time)
            lags.append(reading.time - reading.stereo.capture_time)
    assert 29 <= len(captures) <= 31
    assert min(lags) >= latency - 1e-9
    assert max(lags) <= latency + 1.0 / 30 + sim.control_period + 1e-9
    sim.close()


def test_a_frame_carries_the_encoders_of_its_capture_time(profile: RobotProfile) -> None:
    sim = SimBackend(settings(seed=2, **{"sim.gap.encoder_noise_deg": 0.0}), profile)
    command = Command.zero(profile)
    turned = profile.head.fixation[-1]  # a joint that turns a camera
    pan = profile.index([turned])[0]
    head = np.zeros(len(profile.head.joints))
    head[list(profile.head.joints).index(turned)] = 0.5  # [rad/s]
    moving = Command(arms=command.arms, head=head, hip=command.hip, platform_twist=command.platform_twist,
                     hands=command.hands)
    history = {}
    for _ in range(40):
        sim.send(moving)
        sim.step()
        reading = sim.read()
        history[round(reading.time, 6)] = reading.q[pan]
        frame = reading.stereo
    assert frame is not None
    # The eye moved since capture; the frame's reading is the one from capture time.
    assert abs(reading.q[pan] - frame.q_capture[pan]) > 0.01
    recorded = [t for t in history if abs(t - frame.capture_time) < 0.006]
    assert recorded
    assert abs(history[recorded[0]] - frame.q_capture[pan]) < 0.5 * 0.011
    sim.close()


def _moving_head(profile: RobotProfile) -> Command:
    command = Command.zero(profile)
    head = np.full(len(profile.head.joints), 0.4)  # [rad/s] every head joint: the view changes from frame to frame
    return Command(arms=command.arms, head=head, hip=command.hip, platform_twist=np.array([0.05, 0.0, 0.1]),
                   hands=command.hands)


def test_a_frame_drawn_on_demand_is_the_frame_drawn_at_capture(profile: RobotProfile) -> None:
    """Oracle: the same simulation drawing every frame at capture. Frames on demand are looked at only after the
    scene has moved on (0.6 s later) and must still show, pixel for pixel, what the cameras saw at capture."""
    every = SimBackend(settings(seed=5, **{"sim.frames": "every"}), profile)
    on_demand = SimBackend(settings(seed=5, **{"sim.frames": "on_demand"}), profile)
    frames: dict[str, dict[int, object]] = {"every": {}, "on_demand": {}}
    command = _moving_head(profile)
    for _ in range(60):
        for name, sim in (("every", every), ("on_demand", on_demand)):
            sim.send(command)
            sim.step()
            frame = sim.read().stereo
            if frame is not None:
                frames[name][frame.sequence] = frame
    assert frames["every"].keys() == frames["on_demand"].keys() and len(frames["every"]) >= 15
    assert on_demand.stats.frames_drawn == 0 and every.stats.frames_drawn == every.stats.frames_captured
    assert not any(f.drawn for f in frames["on_demand"].values())
    looked_at = sorted(frames["every"])[::3]
    for k in looked_at:
        eager, deferred = frames["every"][k], frames["on_demand"][k]
        assert deferred.capture_time == eager.capture_time
        np.testing.assert_array_equal(deferred.q_capture, eager.q_capture)
        for side in SIDES:
            np.testing.assert_array_equal(deferred.image(side), eager.image(side))
        assert not deferred.left.flags.writeable
    assert on_demand.stats.frames_drawn == len(looked_at)  # each looked-at frame drawn once, the others never
    consecutive = [frames["every"][k].left for k in sorted(frames["every"])[:2]]
    assert not np.array_equal(*consecutive)  # the scene did change between frames: the comparison can fail
    with pytest.raises(AttributeError):
        deferred.sequence = 0  # type: ignore[misc]
    every.close()
    on_demand.close()


def test_frames_drawn_ahead_in_a_second_process_are_the_frames_drawn_at_capture(profile: RobotProfile) -> None:
    """Oracle: the serial path. Half the frames are looked at as they arrive (drawn by the second process), the
    rest only at the end, long after their slot in shared memory was drawn over (drawn again here); frames
    captured while the commands said none are wanted are not sent to be drawn (drawn here when looked at)."""
    every = SimBackend(settings(seed=6, **{"sim.frames": "every"}), profile)
    ahead = SimBackend(settings(seed=6, **{"sim.frames": "ahead"}), profile)
    moving = _moving_head(profile)
    pairs: dict[int, list] = {}
    for k in range(60):
        command = dataclasses.replace(moving, frames_wanted=k % 20 < 12)
        for sim in (every, ahead):
            sim.send(command)
            sim.step()
        eager, drawn = every.read().stereo, ahead.read().stereo
        if eager is None or drawn is None:  # none delivered yet (the latency)
            assert eager is None and drawn is None
            continue
        assert eager.sequence == drawn.sequence
        if eager.sequence % 2 == 0 and eager.sequence not in pairs:
            _ = drawn.left  # at once
        pairs[eager.sequence] = [eager, drawn]
    assert len(pairs) >= 15
    for eager, drawn in pairs.values():
        for side in SIDES:
            np.testing.assert_array_equal(drawn.image(side), eager.image(side))
    sent = ahead._ahead._submitted  # type: ignore[union-attr]
    assert 0 < sent < ahead.stats.frames_captured  # some frames were drawn ahead, some were not wanted
    process = ahead._ahead._helper.process  # type: ignore[union-attr]
    ahead.close()
    assert process.poll() is not None  # the drawing process is gone
    every.close()


def test_bad_commands_never_reach_the_robot(any_profile: RobotProfile) -> None:
    profile = any_profile
    zero = Command.zero(profile)
    n = len(profile.arms["left"].joints)
    with pytest.raises(CommandError, match="finite"):
        Command(arms={"left": np.full(n, np.nan), "right": np.zeros(n)}, head=zero.head, hip=zero.hip,
                platform_twist=zero.platform_twist, hands=zero.hands)
    with pytest.raises(CommandError, match="closure"):
        Command(arms=zero.arms, head=zero.head, hip=zero.hip, platform_twist=zero.platform_twist,
                hands={"left": 2.0, "right": 0.0})
    sim = SimBackend(settings(robot=profile.name), profile)
    with pytest.raises(CommandError, match=f"arms.left: expected {n} values"):
        sim.send(Command(arms={"left": np.zeros(3), "right": np.zeros(n)}, head=zero.head, hip=zero.hip,
                         platform_twist=zero.platform_twist, hands=zero.hands))
    sim.close()


def test_the_drives_stop_when_the_controller_falls_silent(any_profile: RobotProfile) -> None:
    """Oracle: the encoders (the motors' references, gap off) against velocity x time. Told once to move one
    joint, the motor follows for command_timeout_s, then holds still however long no command comes; told every
    period, it goes on."""
    profile = any_profile
    sim = SimBackend(settings(robot=profile.name, **{"sim.gap.preset": "off", **OPEN_FLOOR}), profile)
    zero = Command.zero(profile)
    speed = 0.2  # [rad/s]
    arm = np.zeros(len(profile.arms["left"].joints))
    arm[3] = speed
    move = Command(arms={"left": arm, "right": np.zeros(arm.size)}, head=zero.head, hip=zero.hip,
                   platform_twist=zero.platform_twist, hands=zero.hands)
    elbow = profile.index(profile.arms["left"].joints)[3]
    timeout = sim.settings.sim.command_timeout_s
    start = sim.read().q[elbow]
    sim.send(move)
    for _ in range(20):  # 0.2 s without a new command
        sim.step()
    assert sim.read().q[elbow] - start == pytest.approx(speed * timeout, abs=speed * sim.model.opt.timestep + 1e-12)
    start = sim.read().q[elbow]
    for _ in range(20):  # the same 0.2 s, told every period
        sim.send(move)
        sim.step()
    assert sim.read().q[elbow] - start == pytest.approx(speed * 0.2, abs=1e-9)
    sim.close()


def test_the_robot_clips_what_exceeds_its_velocity_limits(any_profile: RobotProfile) -> None:
    profile = any_profile
    sim = SimBackend(settings(robot=profile.name, **{"sim.gap.preset": "off", **OPEN_FLOOR}), profile)
    zero = Command.zero(profile)
    n = len(profile.arms["left"].joints)
    fast = Command(arms={"left": np.full(n, 10.0), "right": np.zeros(n)}, head=zero.head, hip=zero.hip,
                   platform_twist=zero.platform_twist, hands=zero.hands)
    index = profile.index(profile.arms["left"].joints)
    before = sim.read().q[index]
    sim.send(fast)
    sim.step()
    moved = np.abs(sim.read().q[index] - before)
    limit = profile.arm_max_velocity("left") * sim.control_period
    assert np.all(moved <= limit + 1e-12)
    assert sim.stats.velocity_clips == 1
    sim.close()


def test_platform_odometry_drifts_from_truth_by_the_slip(profile: RobotProfile) -> None:
    sim = SimBackend(settings(seed=5, **OPEN_FLOOR), profile)
    truth = SimTruth(sim)
    zero = Command.zero(profile)
    drive = Command(arms=zero.arms, head=zero.head, hip=zero.hip, platform_twist=np.array([0.2, 0.0, 0.0]),
                    hands=zero.hands)
    start = truth.T_kitchen_platform()[:3, 3]
    for _ in range(200):  # 2 s at 0.2 m/s
        sim.send(drive)
        sim.step()
    odometry = sim.read().q[profile.index(profile.platform.joints)]
    travelled = truth.T_kitchen_platform()[:3, 3] - start
    assert abs(odometry[0] - 0.4) < 1e-9
    expected = 0.4 * (1 + sim.gap.platform_slip[0])
    assert abs(travelled[0] - expected) < 0.01  # servo lag of the heavy platform
    sim.close()


def test_leaving_out_what_a_camera_cannot_see_draws_the_same_pixels(profile: RobotProfile) -> None:
    """Oracle: the same scene drawn as MuJoCo draws it, every geom and its haze. The head turns and the platform
    drives, so the views sweep over the kitchen, the objects and the robot's own arms; every eye image and the
    people's camera must be the same pixel for pixel, while about half of the geoms are left out of each eye
    image."""
    sim = SimBackend(load_settings(overrides={"seed": 7}, defaults=SCENARIOS["wok"].scene()), profile)
    eye = profile.cameras["left"]
    culled, full = (Renderer(sim.model, eye.width, eye.height, eyes=True, cull=c) for c in (True, False))
    people = {c: Renderer(sim.model, 320, 240, cull=c) for c in (True, False)}
    for renderer in (full, people[False]):
        renderer._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 1  # MuJoCo's default
    command, seen, left_out = _moving_head(profile), [], []
    for step in range(60):
        sim.send(command)
        sim.step()
        if step % 6:
            continue
        for camera in (profile.cameras["left"].device, profile.cameras["right"].device):
            image = culled.render(sim.data, camera)
            left_out.append(culled.left_out)
            np.testing.assert_array_equal(image, full.render(sim.data, camera))
            seen.append(image)
        for overview in CAMERAS:
            np.testing.assert_array_equal(people[True].render(sim.data, overview),
                                          people[False].render(sim.data, overview))
    assert full.left_out == 0 and min(left_out) > 0.3 * sim.model.ngeom
    assert not np.array_equal(seen[0], seen[-2])  # the view did change: the comparison can fail
    for renderer in (culled, full, *people.values()):
        renderer.close()
    sim.close()


def _cup_silhouette(kind: str, slices: int) -> np.ndarray:
    """The mask of a cup-sized cylinder seen obliquely from 0.5 m, drawn as MuJoCo's own cylinder or as the
    simulator's mesh (``kind``), at ``slices`` for MuJoCo's round geoms."""
    spec = mujoco.MjSpec()
    spec.visual.quality.numslices, spec.visual.quality.numstacks = slices, max(4, slices // 3)
    spec.visual.quality.shadowsize = spec.visual.quality.offsamples = 0
    camera = spec.worldbody.add_camera(name="eye", pos=[0.0, -0.45, 0.35], fovy=30)
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = [1, 0, 0, 0, 0.62, 0.78]
    radius, half = 0.04, 0.06
    if kind == "mesh":
        vertices, faces = cylinder_mesh(radius, half)
        spec.add_mesh(name="cup", uservert=vertices.ravel().tolist(), userface=faces.ravel().tolist())
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname="cup", rgba=[0.1, 0.3, 0.9, 1])
    else:
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[radius, half, 0], rgba=[0.1, 0.3, 0.9, 1])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = Renderer(model, 640, 480)
    image = renderer.render(data, "eye")
    renderer.close()
    return image.sum(axis=2) > 30  # the background is black


def test_the_cup_s_mesh_draws_the_silhouette_of_a_fine_cylinder_whatever_the_slices() -> None:
    """Oracle: MuJoCo's own cylinder at 48 slices (what the eyes saw before sim.slices). The mesh keeps that
    silhouette at 24 slices, to a few edge pixels; MuJoCo's own cylinder at 24 slices does not (so the comparison
    can fail: about a hundred pixels of its edge move)."""
    fine = _cup_silhouette("cylinder", 48)
    area = int(fine.sum())
    assert area > 10_000  # the cup fills a good part of the view
    assert (_cup_silhouette("mesh", 24) ^ fine).sum() <= 10
    assert (_cup_silhouette("cylinder", 24) ^ fine).sum() > 50
