"""The stoppable worker pool (bioloid.simulation.workers): results, errors, dead workers.

The signals themselves are tested on real process groups in tests/cli/test_stopping.py.
"""

from __future__ import annotations

import os
import signal

import pytest

from bioloid.errors import InputError, SimulationError
from bioloid.simulation.workers import StopGuard, Stopped, map_jobs


def square_and_pid(x: int) -> tuple[int, int]:
    return x * x, os.getpid()


def fail_on_three(x: int) -> int:
    if x == 3:
        raise InputError(f"job {x} refused")
    return x


def die_on_two(x: int) -> int:
    if x == 2:
        os._exit(7)
    return x


@pytest.mark.parametrize("workers", [1, 2])
def test_results_in_the_jobs_order_and_each_sees_every_one(workers: int) -> None:
    seen: list[tuple[int, int]] = []
    out = map_jobs(square_and_pid, [(x,) for x in range(9)], workers, seen.append)
    assert [v for v, _ in out] == [x * x for x in range(9)]
    assert sorted(seen) == sorted(out)
    pids = {p for _, p in out}
    assert (pids == {os.getpid()}) if workers == 1 else (os.getpid() not in pids)


def test_a_job_error_is_raised_in_the_parent() -> None:
    with pytest.raises(InputError, match="job 3 refused"):
        map_jobs(fail_on_three, [(x,) for x in range(6)], 2)


def test_a_dead_worker_is_an_error_naming_its_exit_code() -> None:
    with pytest.raises(SimulationError, match=r"exit code 7\) running job 2"):
        map_jobs(die_on_two, [(x,) for x in range(4)], 2)


def test_a_signal_waits_for_the_checkpoint_and_a_second_is_ignored() -> None:
    guard = StopGuard()
    done = []
    with pytest.raises(Stopped) as info:
        with guard.protect():
            guard.handler(signal.SIGTERM, None)  # arrives mid-checkpoint: recorded only
            guard.handler(signal.SIGINT, None)  # a second one: ignored
            done.append("checkpoint written")
    assert done == ["checkpoint written"] and info.value.signum == signal.SIGTERM
    assert isinstance(info.value, KeyboardInterrupt)  # every `except KeyboardInterrupt` runs
