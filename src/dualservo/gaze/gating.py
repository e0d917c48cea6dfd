"""No visual update during fast gaze shifts (paper IV-A).

While the head turns fast the images blur and the joint readings at capture
are least trustworthy (the links lag their motors). The gate remembers the
gaze speed it commanded and lets a frame through only if that speed stayed
below the limit for a short settling time before the frame's capture.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np


class UpdateGate:
    def __init__(self, speed_limit: float, settle_s: float, history_s: float = 2.0) -> None:
        self.speed_limit = speed_limit
        self.settle_s = settle_s
        self.history_s = history_s
        self._commands: deque[tuple[float, float]] = deque()  # (time from which it holds, speed [rad/s])
        self.passed = 0
        self.blocked = 0

    def record(self, time: float, gaze_velocities: np.ndarray) -> None:
        """Note the gaze joint velocities commanded from ``time`` on."""
        self._commands.append((time, math.sqrt(gaze_velocities @ gaze_velocities)))
        while len(self._commands) > 1 and self._commands[1][0] < time - self.history_s:
            self._commands.popleft()

    def speed_at(self, time: float) -> float:
        """The commanded gaze speed in force at ``time`` [rad/s] (0 before any command)."""
        speed = 0.0
        for start, value in self._commands:
            if start > time:
                break
            speed = value
        return speed

    def max_speed(self, start: float, end: float) -> float:
        """Largest commanded gaze speed over [start, end] (the newest commands are looked at first)."""
        peak = 0.0
        for t, v in reversed(self._commands):
            if t <= end:
                peak = max(peak, v)
            if t <= start:  # the command in force at ``start``: nothing older matters
                break
        return peak

    def would_allow(self, capture_time: float) -> bool:
        """Whether a frame captured at ``capture_time`` would pass, as far as the commands recorded so far tell
        (no count)."""
        return self.max_speed(capture_time - self.settle_s, capture_time) <= self.speed_limit

    def allows(self, capture_time: float) -> bool:
        """Whether a frame captured at ``capture_time`` may update estimates; counts the decision."""
        ok = self.would_allow(capture_time)
        if ok:
            self.passed += 1
        else:
            self.blocked += 1
        return ok
