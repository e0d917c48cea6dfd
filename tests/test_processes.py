"""Helper processes and where they run (processes.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from dualservo.errors import SettingsError
from dualservo.processes import apart, current_cpu
from dualservo.settings import load_settings

CPUS = os.sched_getaffinity(0)


def test_the_current_cpu_is_one_the_thread_may_run_on() -> None:
    os.sched_setaffinity(0, {min(CPUS)})  # oracle: a thread allowed one CPU runs on it
    try:
        assert current_cpu() == min(CPUS)
    finally:
        os.sched_setaffinity(0, CPUS)


@pytest.mark.skipif(len(CPUS) < 2, reason="needs two CPUs")
def test_the_loop_keeps_its_cpu_and_the_helpers_get_the_others_until_the_block_ends() -> None:
    helper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        with apart([helper.pid]) as pinned:
            mine, theirs = os.sched_getaffinity(0), os.sched_getaffinity(helper.pid)
            assert pinned
            assert len(mine) == 1 and mine | theirs == CPUS and not mine & theirs
            assert current_cpu() in mine
        assert os.sched_getaffinity(0) == CPUS and os.sched_getaffinity(helper.pid) == CPUS
    finally:
        helper.kill()
        helper.wait()


def test_nothing_is_pinned_without_helpers_or_for_a_helper_gone() -> None:
    with apart([]) as pinned:
        assert not pinned and os.sched_getaffinity(0) == CPUS
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    with apart([gone.pid]) as pinned:  # the loop still keeps its core; the helper is no error
        assert pinned == (len(CPUS) >= 2)
    assert os.sched_getaffinity(0) == CPUS


def test_cores_must_be_apart_or_shared() -> None:
    assert load_settings().sim.cores == "apart"
    with pytest.raises(SettingsError, match="cores"):
        load_settings(overrides={"sim.cores": "pinned"})
