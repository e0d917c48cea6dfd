"""Perception beside the control loop (perception/pipeline.py, perception/worker.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dualservo.config import SettingsError
from dualservo.errors import HelperStoppedError
from dualservo.evaluation.perception import random_scene
from dualservo.model import NominalModel
from dualservo.perception import Percept, Perception
from dualservo.perception.pipeline import PerceptionPipeline
from dualservo.robot import RobotProfile, StereoFrame
from dualservo.sim import SimBackend
from tests.conftest import settings


def _scenes(profile: RobotProfile, nominal: NominalModel, count: int) -> list[StereoFrame]:
    backend = SimBackend(settings(seed=21), profile)
    rng = np.random.default_rng(21)
    frames = []
    for _ in range(count):
        random_scene(backend, nominal, rng)
        frame = backend.read().stereo
        assert frame is not None
        _ = frame.left, frame.right
        frames.append(frame)
    backend.close()
    return frames


def test_a_percept_from_the_perception_process_is_the_percept_perceived_in_the_loop(
        profile: RobotProfile, nominal: NominalModel) -> None:
    """Oracle: perceiving in the loop. Every field of every percept (markers, objects, cameras) is the same, bit
    for bit, but the time it took."""
    config = settings().perception
    here = Perception(nominal, config, settings().objects)
    pipeline = PerceptionPipeline(Perception(nominal, config, settings().objects), 1, "process")
    assert pipeline.in_process
    seen = 0
    for k, frame in enumerate(_scenes(profile, nominal, 8)):
        while not pipeline._process.ready():  # type: ignore[union-attr]  # in the loop while it starts
            pass
        pipeline.submit(k, frame, ["wok", "cup", "carton"], {}, None, None, None)
        assert pipeline.busy and not pipeline.due(k) and pipeline.due(k + 1)
        percept, capture = pipeline.take()
        expected = here.perceive(frame, ["wok", "cup", "carton"])
        assert capture is None and percept.sequence == frame.sequence
        _assert_same(dataclasses.replace(percept, seconds=expected.seconds, image_seconds=expected.image_seconds),
                     expected)
        seen += len(percept.markers) + len(percept.objects)
    assert seen >= 4  # the scenes had something in them
    assert pipeline.worked > 0 and pipeline.loop_seconds < pipeline.worked * 2
    pipeline.close()


def _assert_same(a: object, b: object, where: str = "percept") -> None:
    """Equal, bit for bit, through dataclasses, containers and arrays."""
    assert type(a) is type(b), where
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            _assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where  # type: ignore[attr-defined]
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")  # type: ignore[index]
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where  # type: ignore[arg-type]
        for k, (x, y) in enumerate(zip(a, b, strict=True)):  # type: ignore[call-overload]
            _assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b, where


class _Counting:
    """A stand-in perception: a percept naming the frame it was given."""

    def __init__(self) -> None:
        self.calls: list[int] = []

    def perceive(self, frame: StereoFrame, *args: object) -> Percept:
        self.calls.append(frame.sequence)
        return Percept(frame.capture_time, frame.sequence, None)


def _frame(sequence: int) -> StereoFrame:
    image = np.zeros((4, 4, 3), np.uint8)
    return StereoFrame(image, image, 0.03 * sequence, np.zeros(3), sequence)


@pytest.mark.parametrize("delay", [0, 1, 4])
def test_a_percept_is_used_the_set_number_of_ticks_later_or_when_the_next_frame_comes(delay: int) -> None:
    """Oracle: the rule itself, tick by tick. Frames come at ticks 0, 3, 10: the first is taken at ``delay``
    (or at 3 when the second comes first), the last ``delay`` ticks after 10."""
    perception = _Counting()
    pipeline = PerceptionPipeline(perception, delay, "inline")  # type: ignore[arg-type]
    arrivals = {0: 0, 3: 1, 10: 2}
    taken: dict[int, int] = {}
    for tick in range(20):
        fresh = tick in arrivals
        if pipeline.due(tick) or (fresh and pipeline.busy):
            taken[pipeline.take()[0].sequence] = tick
        if fresh:
            pipeline.submit(tick, _frame(arrivals[tick]), [], {}, None, None, None)
            if pipeline.due(tick):
                taken[pipeline.take()[0].sequence] = tick
    assert perception.calls == [0, 1, 2]
    assert taken == {0: min(delay, 3), 1: 3 + min(delay, 7), 2: 10 + delay}


def test_the_perception_process_gone_is_a_clear_error(profile: RobotProfile, nominal: NominalModel) -> None:
    """Killed with a frame in flight (suspended first, so that it cannot have answered): taking the percept says
    so, and so does sending it another frame."""
    import os
    import signal

    pipeline = PerceptionPipeline(Perception(nominal, settings().perception, settings().objects), 2, "process")
    pipeline.start()
    process = pipeline._process
    assert process is not None and pipeline.pid is not None
    frame = _scenes(profile, nominal, 1)[0]
    os.kill(pipeline.pid, signal.SIGSTOP)
    pipeline.submit(0, frame, [], {}, None, None, None)
    process._helper.process.kill()
    process._helper.process.wait()
    with pytest.raises(HelperStoppedError, match="the perception process .* stopped"):
        pipeline.take()
    with pytest.raises(HelperStoppedError, match="the perception process .* stopped"):
        pipeline.submit(1, frame, [], {}, None, None, None)
    pipeline.close()


def test_a_hung_perception_process_is_an_error_after_the_reply_timeout(profile: RobotProfile,
                                                                       nominal: NominalModel) -> None:
    """Oracle: the wall clock. A suspended process (SIGSTOP) is given ``reply_timeout_s``, then named; resumed, it
    closes as usual."""
    import os
    import signal
    import time

    pipeline = PerceptionPipeline(Perception(nominal, settings().perception, settings().objects), 2, "process",
                                  reply_timeout_s=0.3)
    pipeline.start()
    frame = _scenes(profile, nominal, 1)[0]
    pipeline.submit(0, frame, [], {}, None, None, None)
    assert pipeline.take()[0].sequence == frame.sequence  # answers while it runs
    pid = pipeline.pid
    assert pid is not None
    os.kill(pid, signal.SIGSTOP)
    try:
        pipeline.submit(1, frame, [], {}, None, None, None)
        began = time.monotonic()
        with pytest.raises(HelperStoppedError, match="did not answer within 0.3 s"):
            pipeline.take()
        assert 0.3 <= time.monotonic() - began < 3.0  # not before its timeout; soon after (a slow machine too)
    finally:
        os.kill(pid, signal.SIGCONT)
    pipeline.close()


@pytest.mark.parametrize(("key", "value", "message"), [
    ("perception.worker", "thread", "worker must be 'process' or 'inline'"),
    ("perception.delay_ticks", -1, "delay_ticks must be a whole number of ticks, at least 0"),
    ("perception.delay_ticks", 1.5, "delay_ticks"),
    ("perception.reply_timeout_s", float("nan"), "reply_timeout_s: expected a finite number"),
    ("perception.reply_timeout_s", 0.0, "reply_timeout_s must be positive"),
])
def test_bad_perception_pipeline_settings_are_named(key: str, value: object, message: str) -> None:
    with pytest.raises(SettingsError, match=message):
        settings(**{key: value})
