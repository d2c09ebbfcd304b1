"""world.waiting: the clocks waits give up on (a process's CPU time, the fair-share
clock) and a wait that gives up on each of them."""

import os
import subprocess
import sys
import time

import pytest

from world.waiting import ShareClock, cpu_seconds, run_patiently, share_of_a_core, wait_for


def test_cpu_seconds_count_a_busy_process_and_not_a_gone_one():
    before = cpu_seconds(os.getpid())
    end = time.process_time() + 0.2
    while time.process_time() < end:
        pass
    assert cpu_seconds(os.getpid()) - before >= 0.15
    assert cpu_seconds(2**22 + 1) is None  # above the largest pid Linux gives


def test_share_clock_runs_no_faster_than_the_wall():
    assert 0.0 < share_of_a_core() <= 1.0
    clock, t0 = ShareClock(), time.monotonic()
    time.sleep(0.05)
    assert clock.elapsed() <= time.monotonic() - t0


def test_wait_gives_up_after_the_processes_cpu_budget():
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        t0 = cpu_seconds(burner.pid)
        with pytest.raises(AssertionError, match="not after 0.3 s of CPU"):
            wait_for(lambda: False, "never", pids=[burner.pid], cpu=0.3)
        assert cpu_seconds(burner.pid) - t0 > 0.3
    finally:
        burner.kill()
        burner.wait()


def test_wait_returns_the_value_and_gives_up_on_the_share_clock():
    assert wait_for(lambda: 7, "at once", timeout=0.1) == 7
    with pytest.raises(AssertionError, match="fair share"):
        wait_for(lambda: False, "never", timeout=0.05)


def test_run_patiently_returns_output_and_kills_on_timeout():
    done = run_patiently([sys.executable, "-c", "print('out')"], 30)
    assert (done.returncode, done.stdout) == (0, "out\n")
    with pytest.raises(subprocess.TimeoutExpired):
        run_patiently([sys.executable, "-c", "import time; time.sleep(60)"], 0.2)
