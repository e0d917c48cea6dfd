"""A frame's capture configuration from the encoder readings round it (estimation/readings.py)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dualservo.estimation import ReadingHistory
from dualservo.estimation.readings import LATENCY_S
from dualservo.robot import StereoFrame

PERIOD = 0.01  # [s] the control ticks' readings
LATENCY = 0.033  # [s] the default gap's camera latency: the readings after the capture that the loop has by then


def _fed(history: ReadingHistory, joint: Callable[[float], np.ndarray], capture: float, noise: float = 0.0,
         rng: np.random.Generator | None = None) -> None:
    """Readings of ``joint(t)`` every tick up to a latency after ``capture``, with Gaussian noise of ``noise``."""
    for t in np.arange(0.0, capture + LATENCY, PERIOD):
        q = joint(float(t))
        history.add(float(t), q + rng.normal(0.0, noise, q.shape) if rng is not None else q)


def test_joints_moving_steadily_are_read_exactly_at_the_capture() -> None:
    """A line per joint: joints at rest and at constant speed (the gaze's frames come while the head is slow)
    are where they were at the capture, between two ticks, to rounding."""
    def joint(t: float) -> np.ndarray:
        return np.array([0.3, 0.3 + 0.1 * t, -0.2 - 0.8 * t])
    capture = 1.234  # between two ticks
    history = ReadingHistory(0.05)
    _fed(history, joint, capture)
    assert np.allclose(history.at(capture, joint(capture)), joint(capture), atol=1e-12, rtol=0)


def test_the_noise_of_one_reading_becomes_that_of_several() -> None:
    """Still joints, readings with independent noise (sigma 0.02 deg, the default gap's): over 2000 seeded captures
    the fitted configuration is off by at most 0.4 sigma (standard deviation; about a dozen readings fall in the
    window), the frame's own reading by sigma."""
    rng = np.random.default_rng(7)
    sigma = np.radians(0.02)
    errors, own = [], []
    for k in range(2000):
        history = ReadingHistory(0.05)
        capture = 1.0 + 0.003 * (k % 10)
        _fed(history, lambda t: np.zeros(4), capture, sigma, rng)
        q_capture = rng.normal(0.0, sigma, 4)
        errors.append(history.at(capture, q_capture))
        own.append(q_capture)
    assert 0.9 * sigma <= np.std(own) <= 1.1 * sigma
    assert np.std(errors) <= 0.4 * sigma
    assert abs(np.mean(errors)) <= 0.02 * sigma


def test_a_joint_that_jumped_keeps_the_frames_own_reading() -> None:
    """A joint whose readings jump inside the window (a person placing the arm while teaching) is no line: it keeps
    the frame's own reading, while the joints that moved steadily are fitted (a line through the jump would put
    the capture between the two poses)."""
    def joint(t: float) -> np.ndarray:
        return np.array([0.1 + 0.2 * t, 0.5 if t < 0.985 else 0.9])
    capture = 1.0
    history = ReadingHistory(0.05)
    _fed(history, joint, capture)
    q_capture = joint(capture) + [0.001, 0.001]
    q = history.at(capture, q_capture)
    assert abs(q[0] - joint(capture)[0]) <= 1e-3 / 5 and q[1] == q_capture[1]


def test_without_enough_readings_the_frames_own_are_kept() -> None:
    """A window of 0 (the controller before), no readings yet, or only non-finite ones: the frame's readings as
    they came; a non-finite reading is left out of the fit."""
    q_capture = np.array([0.1, 0.2])
    assert ReadingHistory(0.0).at(1.0, q_capture) is q_capture
    history = ReadingHistory(0.05)
    assert history.at(1.0, q_capture) is q_capture
    history.add(0.99, np.array([np.nan, 0.2]))
    history.add(1.01, np.array([0.1, np.inf]))
    assert history.at(1.0, q_capture) is q_capture
    history.add(0.98, np.array([0.1, 0.2]))
    history.add(1.02, np.array([0.1, 0.2]))
    assert np.allclose(history.at(1.0, q_capture), q_capture, atol=1e-12)  # now fitted, from finite readings only
    assert history.at(1.0, q_capture) is not q_capture


def test_old_readings_are_dropped() -> None:
    """Readings too old for a frame still to come (``LATENCY_S`` before the window) are not kept: the fit at a
    capture long past has none left and keeps the frame's own; one 0.2 s ago still has its readings."""
    history = ReadingHistory(0.05)
    _fed(history, lambda t: np.zeros(2), 5.0)
    own = np.full(2, 1e-3)
    assert history.at(1.0, own)[0] == 1e-3
    assert history.at(5.0 + LATENCY - 0.2, own)[0] < 0.2e-3
    assert len(history._readings) <= (LATENCY_S + 0.05) / PERIOD + 1


def test_a_frame_with_other_readings_keeps_its_images_drawn_once() -> None:
    """``StereoFrame.with_readings``: the same images, time and sequence; a deferred frame draws once for both."""
    draws: list[int] = []

    def draw() -> tuple[np.ndarray, np.ndarray]:
        draws.append(1)
        return np.zeros((4, 6, 3), np.uint8), np.ones((4, 6, 3), np.uint8)
    frame = StereoFrame.deferred(draw, 1.5, np.zeros(3), 7)
    other = frame.with_readings(np.ones(3))
    assert other.capture_time == 1.5 and other.sequence == 7 and np.array_equal(other.q_capture, np.ones(3))
    assert np.array_equal(other.right, np.ones((4, 6, 3))) and frame.right is other.right and len(draws) == 1
    assert np.array_equal(frame.q_capture, np.zeros(3))
    assert frame.with_readings(frame.q_capture) is frame  # nothing fitted (the default): no new frame
