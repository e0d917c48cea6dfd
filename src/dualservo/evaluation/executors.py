"""Where trials run: in this process, in a local process pool, or on a Ray cluster.

Every executor takes the trial function and the specs and yields each result
as soon as its trial ends, in whatever order they end; the caller stores it
at once. Trials are pure functions of their spec, so the executor and the
number of workers change when results arrive, never what they are. Each
worker renders with one thread (``LP_NUM_THREADS=1`` for Mesa's llvmpipe):
the executors run one trial per core.
"""

from __future__ import annotations

import multiprocessing
import os
import socket
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from dualservo.errors import DualservoError
from dualservo.evaluation.spec import TrialSpec

TrialFunction = Callable[[TrialSpec], dict[str, Any]]
WORKER_ENV = {"LP_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MUJOCO_GL": "egl"}


class Executor(Protocol):
    name: str

    def run(self, function: TrialFunction, specs: Sequence[TrialSpec]) -> Iterator[dict[str, Any]]:
        """Run every spec; yield results as their trials end."""

    def close(self) -> None: ...


class SerialExecutor:
    """One trial after another, in this process (on one core, as a pool worker would be)."""

    name = "serial"

    def __init__(self) -> None:
        for key, value in WORKER_ENV.items():  # read by Mesa when this process first renders
            os.environ.setdefault(key, value)

    def run(self, function: TrialFunction, specs: Sequence[TrialSpec]) -> Iterator[dict[str, Any]]:
        for spec in specs:
            yield function(spec)

    def close(self) -> None:
        pass


def _worker_init() -> None:
    os.environ.update(WORKER_ENV)


class PoolExecutor:
    """A local pool of ``workers`` processes (spawned: each has its own MuJoCo and GL context)."""

    name = "pool"

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise DualservoError(f"--workers must be at least 1, got {workers}")
        self.workers = workers
        self._pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_worker_init)

    def run(self, function: TrialFunction, specs: Sequence[TrialSpec]) -> Iterator[dict[str, Any]]:
        pending: set[Future[dict[str, Any]]] = {self._pool.submit(function, spec) for spec in specs}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in finished:
                    try:
                        yield future.result()
                    except BrokenProcessPool:
                        raise DualservoError("a worker process died (out of memory, or killed); the finished "
                                             "trials are kept: run again with --resume") from None
        finally:
            for future in pending:
                future.cancel()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor:
    """Trials as Ray tasks, one CPU each: ``address`` "local" starts Ray here, "auto" or HOST:PORT joins a cluster."""

    name = "ray"

    def __init__(self, address: str, workers: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise DualservoError("--ray needs Ray: pip install 'dualservo[ray]'") from None
        self._ray = ray
        env = {"env_vars": dict(WORKER_ENV)}
        if address not in ("local", "auto"):
            _check_reachable(address)  # Ray itself retries an unreachable head for minutes
        try:
            if address == "local":
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, runtime_env=env,
                         configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, runtime_env=env, configure_logging=False)
        except Exception as e:  # Ray raises ConnectionError, RuntimeError, ValueError, ... for a bad address
            first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise DualservoError(f"cannot reach the Ray cluster at {address!r}: {first}") from None

    def run(self, function: TrialFunction, specs: Sequence[TrialSpec]) -> Iterator[dict[str, Any]]:
        ray = self._ray
        remote = ray.remote(num_cpus=1, max_retries=0)(function)
        pending = [remote.remote(spec) for spec in specs]
        try:
            while pending:
                finished, pending = ray.wait(pending, num_returns=1)
                for ref in finished:
                    yield ray.get(ref)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def close(self) -> None:
        self._ray.shutdown()


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise DualservoError(f"--ray: expected local, auto or HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise DualservoError(f"cannot reach the Ray cluster at {address!r}: {e.strerror or e}") from None


def make_executor(workers: int, ray_address: str | None) -> Executor:
    """``--workers K`` (1: this process) or ``--ray local|auto|HOST:PORT``."""
    if ray_address is not None:
        return RayExecutor(ray_address, workers)
    if workers == 1:
        return SerialExecutor()
    return PoolExecutor(workers)
