"""Fixtures for the test world's own tests.

DDS tests take the `domain_id` fixture: a domain id unique within this pytest run
(offset by the process id, so runs sharing a namespace rarely collide), and it fails
unless the process is in a private network namespace holding only loopback (run the
suite as `tests/isolated.sh .venv/bin/python -m pytest tests/world`).
"""

import itertools
import os
import socket
import time

import pytest

_BASE = int(os.environ.get("WORLD_DOMAIN_BASE", 10 + (os.getpid() % 8) * 25))
_NEXT = itertools.count()


def only_loopback():
    """True when this process's network namespace has no interface but `lo`."""
    return [name for _, name in socket.if_nameindex()] == ["lo"]


@pytest.fixture
def domain_id():
    if not only_loopback():
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/world")
    return (_BASE + next(_NEXT)) % 230


def wait_until(predicate, timeout, poll=0.01):
    """Poll `predicate()` until true or `timeout` seconds of the fair-share clock
    (`world.waiting`) pass; returns the last value."""
    from world.waiting import ShareClock
    clock = ShareClock()
    while True:
        value = predicate()
        if value or clock.elapsed() >= timeout:
            return value
        time.sleep(poll)
