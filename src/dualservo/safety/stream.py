"""Is the stereo stream alive? New frames must keep coming, and each must show something new.

A camera driver that stops delivering, or that delivers the same buffer again
and again under new timestamps, looks to a controller like a robot that sees
the world standing still: its visual updates would place hands and objects
where they were. A frame whose images are bit for bit those of the frame before
(a fingerprint of a sampled grid of pixels; real image noise makes two real
frames differ) is therefore not fresh and is not perceived.
"""

from __future__ import annotations

import zlib

from dualservo.robot.types import StereoFrame

_STRIDE = 13  # the sampled grid: every 13th pixel of every 13th row (of 640 x 480: 1,850 pixels an image)


def fingerprint(frame: StereoFrame) -> int:
    """A checksum of both images' sampled pixels (draws a deferred frame)."""
    left = frame.left[::_STRIDE, ::_STRIDE]
    right = frame.right[::_STRIDE, ::_STRIDE]
    return zlib.crc32(right.tobytes(), zlib.crc32(left.tobytes()))


class FrameStream:
    """When the last fresh stereo frame came [s], and how many frames were not fresh."""

    def __init__(self) -> None:
        self.last_fresh: float | None = None  # [s] robot time of the last fresh frame's arrival
        self.repeated = 0  # frames dropped as the same images again
        self._fingerprint: int | None = None
        self._started: float | None = None

    def start(self, time: float) -> None:
        if self._started is None:
            self._started = time

    def arrived(self, time: float, frame: StereoFrame | None) -> bool:
        """A new frame came; ``frame``: check its images too (None: not looked at). Whether it is fresh."""
        if frame is not None:
            mark = fingerprint(frame)
            if mark == self._fingerprint:
                self.repeated += 1
                return False
            self._fingerprint = mark
        self.last_fresh = time
        return True

    def stale_for(self, time: float) -> float:
        """[s] since the last fresh frame (since the start, before the first)."""
        since = self.last_fresh if self.last_fresh is not None else self._started
        return 0.0 if since is None else time - since
