"""The joint configuration at a frame's capture, from the encoder readings round it.

A frame carries the encoder readings of its capture, one reading with one reading's noise. Through the head that
noise is the eyes' (0.02 deg on an eye's pan is 0.2 px, which at half a metre is a millimetre of depth); through an
arm it is the hand's kinematic pose at the fix (eq. 1). The frame comes a latency after its capture, so the
controller has read the encoders several times round the capture by then: a straight line fitted to each joint
over those readings and the frame's own, evaluated at the capture, has the noise of several readings, and follows a
joint that moves steadily exactly (the gaze lets frames through only while the head is slow). A reading that is
not finite is left out; with too few readings the frame's own are kept, and so is a joint whose readings the line
misses by more than ``LINE_TOLERANCE`` (RMS): it jumped (a person placing the arm while teaching: a line through
the jump put PR2's hand 6 cm off at its fix, and no later marker was close enough to be its) or turned sharply.

Off by default (``estimation.capture_window_s = 0``). On still frames it halves a marker's error (1.42 -> 0.61 mm
median, ``tests/test_perception.py``), but where the head slows at the end of a gaze shift, the gaze gate already
open, the line misses the knee of the motion by 0.1 deg (one frame's marker 12 mm off, below the tolerance above),
and the eq. (1) fixes, which average up to ten frames of a still hand, took it in: on the out-of-view protocol the
fitted readings were worse (at most 3.1 against 2.2 mm after 10 cm), and the wok's grasp did not change.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from dualservo.robot.types import freeze

MIN_READINGS = 3  # fewer in the window (the frame's own among them): the frame's own readings are kept
LATENCY_S = 0.25  # [s] readings are kept for frames captured up to this long ago (latencies are 33-66 ms)
LINE_TOLERANCE = np.radians(0.3)  # [rad, or m] RMS off the line: no line (the noise: 0.02-0.05 deg a reading)


class ReadingHistory:
    """The encoder readings of the last moments, and from them the configuration at a recent instant."""

    def __init__(self, window_s: float) -> None:
        """``window_s`` [s]: the readings within this of the capture are fitted; 0 keeps the frame's own."""
        if not window_s >= 0:
            raise ValueError(f"window_s must not be negative, got {window_s}")
        self.window_s = window_s
        self._readings: deque[tuple[float, np.ndarray]] = deque()

    def add(self, time: float, q: np.ndarray) -> None:
        """Keep a reading (a finite one) of ``time`` [s]; those too old for any frame still to come are dropped."""
        if self.window_s == 0 or not np.isfinite(q).all():
            return
        self._readings.append((time, q))
        while self._readings[0][0] < time - LATENCY_S - self.window_s:
            self._readings.popleft()

    def at(self, capture_time: float, q_capture: np.ndarray) -> np.ndarray:
        """(nq,) read-only: the configuration at ``capture_time``, fitted to the readings within the window round
        it and the frame's own ``q_capture``; ``q_capture`` itself with fewer than :data:`MIN_READINGS`."""
        near = [(t - capture_time, q) for t, q in self._readings if abs(t - capture_time) <= self.window_s]
        if len(near) + 1 < MIN_READINGS or not np.isfinite(q_capture).all():
            return q_capture
        times = np.array([t for t, _ in near] + [0.0])
        readings = np.vstack([*(q for _, q in near), q_capture])
        (value, _), (residuals, *_) = np.polynomial.polynomial.polyfit(times, readings, 1, full=True)
        lines = residuals <= times.size * LINE_TOLERANCE**2  # the joints whose readings a line follows
        return freeze(np.where(lines, value, q_capture))  # the line's value at the capture
