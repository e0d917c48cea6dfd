"""A helper process: a fresh interpreter running one module, spoken to through two pipes it inherits.

Not a fork (no copied threads or GL contexts) and not multiprocessing's spawn, which would import the caller's
main script again. The helper module ends with ``serve(*connections())``. Messages are pickled with
:func:`send` and :func:`receive` on both sides (plain pickling: ``Connection.send``'s own pickler costs tens of
microseconds more per message).
"""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys
import time
from multiprocessing.connection import Connection
from typing import Any

from dualservo.errors import HelperStoppedError


class Helper:
    """The caller's side: ``requests`` to send, ``replies`` to receive."""

    def __init__(self, module: str, setup: Any, what: str) -> None:
        self.what = what  # for messages: "the eye-drawing process"
        their_requests, my_requests = os.pipe()
        my_replies, their_replies = os.pipe()
        self.process = subprocess.Popen([sys.executable, "-m", module, str(their_requests), str(their_replies)],
                                        pass_fds=(their_requests, their_replies))
        os.close(their_requests)
        os.close(their_replies)
        self.requests = Connection(my_requests, readable=False)
        self.replies = Connection(my_replies, writable=False)
        send(self.requests, setup)
        self._ready: bool | None = None

    def ready(self, timeout_s: float = 60.0) -> bool | None:
        """True once the helper said it is ready (waiting up to ``timeout_s`` for it); None while it is still
        starting; False if it died or said something else."""
        if self._ready is None:
            try:
                if self.replies.poll(timeout_s):
                    self._ready = receive(self.replies) == "ready"
                elif self.process.poll() is not None:
                    self._ready = False
            except (EOFError, OSError):  # it died before it was ready (its error went to stderr)
                self._ready = False
        return self._ready

    def send(self, message: Any) -> None:
        """A request; :class:`HelperStoppedError` if the helper is gone."""
        try:
            send(self.requests, message)
        except (BrokenPipeError, OSError):
            raise HelperStoppedError(f"{self.what} stopped (exit status {self.process.poll()})") from None

    def receive(self, timeout_s: float | None = None) -> Any:
        """The next reply, waiting for it (at most ``timeout_s`` [s] of wall time, None: as long as it lives);
        :class:`HelperStoppedError` if the helper died or did not answer in time."""
        deadline = math.inf if timeout_s is None else time.monotonic() + timeout_s
        while not self.replies.poll(max(0.0, min(0.1, deadline - time.monotonic()))):
            if self.process.poll() is not None and not self.replies.poll():
                raise HelperStoppedError(f"{self.what} stopped (exit status {self.process.returncode})")
            if time.monotonic() >= deadline:
                raise HelperStoppedError(f"{self.what} did not answer within {timeout_s:g} s")
        try:
            return receive(self.replies)
        except (EOFError, OSError):
            raise HelperStoppedError(f"{self.what} stopped") from None

    def close(self) -> None:
        if self.process.poll() is None:
            try:
                send(self.requests, None)
                self.process.wait(5.0)
            except (BrokenPipeError, OSError, subprocess.TimeoutExpired):
                self.process.kill()
        self.requests.close()
        self.replies.close()


def connections() -> tuple[Connection, Connection]:
    """In the helper: (requests, replies), from the pipes named on its command line."""
    return Connection(int(sys.argv[1]), writable=False), Connection(int(sys.argv[2]), readable=False)


def send(connection: Connection, message: Any) -> None:
    connection.send_bytes(pickle.dumps(message, pickle.HIGHEST_PROTOCOL))


def receive(connection: Connection) -> Any:
    return pickle.loads(connection.recv_bytes())
