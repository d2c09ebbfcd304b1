"""Waiting for a condition without a deadline a busy scheduler can miss.

A wall-clock deadline ("the model within 30 s") fails on a loaded machine although
the software is right: at a load of 14 on 2 cores a process gets about a seventh of
a core, so work of 4 s alone takes 30 s. Two clocks that a busy scheduler slows
down with the work, instead of a wall deadline:

- **The processes' own CPU time** (`wait_for` with `pids`): give up only after the
  node doing the work has spent `cpu` seconds of CPU without the condition
  holding — it had the machine and did not deliver. A hung node (no CPU at all)
  is caught by the wall cap, `wall` (generous: minutes).
- **The fair-share clock** (`ShareClock`): wall time scaled by the share of a
  core a runnable process gets, `min(1, cores / load)` (the 1-minute load
  average, read at every poll). A wait of `timeout` share-seconds is `timeout`
  wall seconds on an idle machine and `timeout · load / cores` on a busy one.

Neither ever fails earlier than the same wall deadline would; both only wait
longer when the machine is busy.
"""

import os
import time

CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid):
    """CPU time (user + system) the process `pid` has used, seconds; None when it is
    gone."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None
    # After "(comm)": field 3 of the stat line (state) first; utime is field 14, stime 15.
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def share_of_a_core():
    """The share of a core a runnable process gets now: min(1, cores / load)."""
    load = os.getloadavg()[0]
    cores = os.cpu_count() or 1
    return 1.0 if load <= cores else cores / load


class ShareClock:
    """Seconds of a fair share of the machine since it was made (see the module)."""

    def __init__(self):
        self._last = time.monotonic()
        self._elapsed = 0.0

    def elapsed(self):
        now = time.monotonic()
        self._elapsed += (now - self._last) * share_of_a_core()
        self._last = now
        return self._elapsed


def wait_for(predicate, what, timeout=None, pids=(), cpu=None, wall=600.0, poll=0.01,
             progress=None):
    """Polls `predicate` until it returns something truthy, and returns that.

    Gives up (AssertionError naming `what` and the clock that ran out) when
    - `pids` and `cpu` are given: those processes together spent `cpu` CPU-seconds
      since the wait began;
    - `timeout` is given: `timeout` seconds of the fair-share clock passed;
    - always: `wall` wall seconds passed (the cap for a hung process).
    `progress`, if given, is called at every poll: a value that changes when the
    work moves on (a count of messages received); each change restarts all three
    budgets, so they bound the time to the next step, not to the end.
    """
    start_wall = time.monotonic()
    share = ShareClock()

    def used():
        return sum(c for c in (cpu_seconds(p) for p in pids) if c is not None)

    cpu_start = used() if pids else 0.0
    last = progress() if progress else None
    while True:
        value = predicate()
        if value:
            return value
        if progress:
            now = progress()
            if now != last:
                last = now
                start_wall, share = time.monotonic(), ShareClock()
                cpu_start = used() if pids else 0.0
        if pids and cpu is not None and used() - cpu_start > cpu:
            raise AssertionError(f"{what}: not after {cpu} s of CPU of the process(es) "
                                 f"({time.monotonic() - start_wall:.1f} s wall)")
        if timeout is not None and share.elapsed() > timeout:
            raise AssertionError(f"{what}: timed out after {timeout} s of a fair share of "
                                 f"the machine ({time.monotonic() - start_wall:.1f} s wall)")
        if time.monotonic() - start_wall > wall:
            raise AssertionError(f"{what}: timed out after {wall} s wall")
        time.sleep(poll)


def run_patiently(args, timeout, **kwargs):
    """`subprocess.run(args, capture_output=True, text=True, timeout=timeout, ...)` with
    the timeout on the fair-share clock: a scenario that takes 100 s alone is not
    killed at 170 s wall on a machine that gives it a fifth of a core."""
    import subprocess
    clock = ShareClock()
    with subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          **kwargs) as p:
        while True:
            try:
                out, err = p.communicate(timeout=1.0)
                return subprocess.CompletedProcess(args, p.returncode, out, err)
            except subprocess.TimeoutExpired:
                if clock.elapsed() > timeout:
                    p.kill()
                    out, err = p.communicate()
                    raise subprocess.TimeoutExpired(args, timeout, out, err) from None
