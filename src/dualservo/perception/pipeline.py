"""Perception beside the control loop: a frame's percept is used a fixed number of ticks after the frame came.

On a robot, vision runs beside the control loop (ARMAR-III's on computers of
its own) and its result arrives some time after the frame; the loop goes on
meanwhile with the estimates it has. :class:`PerceptionPipeline` gives each
delivered frame's percept back ``delay_ticks`` control ticks later, never
sooner and never later, so a run is the same whether the work is done in a
process of its own while physics and control go on (``worker = "process"``,
on a second core; ``perception/worker.py``) or at once in the delivering tick
(``"inline"``). With ``delay_ticks = 0`` the percept is used in the tick that
delivered its frame, and the work is always inline.

One frame is in flight at a time: a frame that comes while one is still in
flight first takes that one's percept (earlier than its due tick, with either
worker). A process that died (looked for every ``WATCH_TICKS`` ticks and when a
percept is taken), or that does not answer within ``reply_timeout_s`` of wall
time, raises ``HelperStoppedError`` (the controller's safety monitor then stops
the robot).
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from dualservo.model import KinematicState
from dualservo.perception.perceiver import Percept, Perception
from dualservo.perception.regions import Focus
from dualservo.perception.settings import PERCEPTION_WORKERS
from dualservo.perception.worker import PerceptionProcess
from dualservo.robot.types import StereoFrame

WATCH_TICKS = 5  # how often the loop looks whether the perceiving process lives (a system call, about 2 us)


@dataclass(slots=True)
class _InFlight:
    due: int  # the tick at which its percept is used
    percept: Percept | None  # None: the process has it
    capture: KinematicState | None  # the kinematic state of the frame's capture readings


class PerceptionPipeline:
    def __init__(self, perception: Perception, delay_ticks: int, worker: str, reply_timeout_s: float = 1.0) -> None:
        if worker not in PERCEPTION_WORKERS:
            raise ValueError(f"perception worker must be one of {', '.join(PERCEPTION_WORKERS)}, got {worker!r}")
        if delay_ticks < 0:
            raise ValueError(f"perception delay must be at least 0 ticks, got {delay_ticks}")
        self.perception = perception
        self.delay_ticks = delay_ticks
        self.reply_timeout_s = reply_timeout_s  # [s] wall time the process has to answer (else HelperStoppedError)
        self._process: PerceptionProcess | None = None
        if worker == "process" and delay_ticks > 0:
            self._process = PerceptionProcess(perception.profile, perception.settings, perception.catalog,
                                              perception.head_eye.calibration, perception.nominal.arm_calibration)
            weakref.finalize(self, self._process.close)
        self._in_flight: _InFlight | None = None
        self.loop_seconds = 0.0  # [s] of the loop's time: perceiving inline, or sending to and waiting for the process
        self.worked = 0.0  # [s] perception's own time, wherever it ran

    @property
    def in_process(self) -> bool:
        """Frames are perceived in a process of their own."""
        return self._process is not None

    @property
    def pid(self) -> int | None:
        """The perceiving process's id (None: perceived inline)."""
        return None if self._process is None else self._process.pid

    def start(self, wait_s: float = 60.0) -> None:
        """Wait (up to ``wait_s``) for the perception process to be ready, as a robot's vision computer is up
        before its task starts; until it is, frames are perceived in the loop."""
        if self._process is not None:
            self._process.ready(wait_s)

    @property
    def busy(self) -> bool:
        """A frame is in flight."""
        return self._in_flight is not None

    def submit(self, tick: int, frame: StereoFrame, wanted: list[str], priors: Mapping[str, np.ndarray],
               capture: KinematicState | None, table_height: float | None, focus: Focus | None,
               held: Mapping[str, np.ndarray] | None = None) -> None:
        """Perceive a frame delivered at ``tick`` (:meth:`Perception.perceive`'s arguments; ``capture`` must not
        change until the percept is taken); take the percept in flight first with :meth:`take`."""
        if self._in_flight is not None:
            raise RuntimeError("a frame is still in flight: take its percept first")
        start = time.perf_counter()
        percept = None
        if self._process is not None and self._process.ready():
            self._process.submit(frame, wanted, priors, table_height, focus, held)
        else:  # inline, or while the process is still starting: the percept is the same
            percept = self.perception.perceive(frame, wanted, priors, capture, table_height, focus, held)
        self.loop_seconds += time.perf_counter() - start
        self._in_flight = _InFlight(tick + self.delay_ticks, percept, capture)

    def watch(self, tick: int) -> None:
        """Every ``WATCH_TICKS`` ticks, whether the perceiving process still lives (else ``HelperStoppedError``):
        one that died is then noticed within 50 ms, not only when a percept it owes is taken; while the gaze
        gate turns frames away none is owed (a wok run's process killed at 5.0 s went unnoticed for 0.67 s)."""
        if self._process is not None and tick % WATCH_TICKS == 0:
            self._process.check()

    def due(self, tick: int) -> bool:
        return self._in_flight is not None and tick >= self._in_flight.due

    def take(self) -> tuple[Percept, KinematicState | None]:
        """The percept in flight and the capture state it was sent with, waiting for the process if need be."""
        flight = self._in_flight
        if flight is None:
            raise RuntimeError("no frame in flight")
        self._in_flight = None
        percept = flight.percept
        if percept is None:
            assert self._process is not None
            start = time.perf_counter()
            percept = self._process.result(self.reply_timeout_s)
            self.loop_seconds += time.perf_counter() - start
        self.worked += percept.seconds
        return percept, flight.capture

    def close(self) -> None:
        """Stop the process (a frame in flight is dropped)."""
        self._in_flight = None
        if self._process is not None:
            self._process.close()
