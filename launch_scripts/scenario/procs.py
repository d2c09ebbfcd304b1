"""Child processes of a scenario: start, stop politely, kill -9, restart.

Every child writes its stdout and stderr to one log file, gets `SIGTERM` if the
orchestrator dies (Linux `PR_SET_PDEATHSIG`), and is stopped by its own pid only.
`ProcessGroup` stops all of them, newest first, on exit.
"""

import ctypes
import os
import signal
import subprocess
import time

_PR_SET_PDEATHSIG = 1


def _die_with_parent():
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


class Proc:
    """One child process, restartable: `argv` with `env` additions, output to `log`."""

    def __init__(self, name, argv, log_path, env=None, cwd=None):
        self.name = name
        self.argv = [str(a) for a in argv]
        self.log_path = log_path
        self.env = dict(os.environ, **(env or {}))
        self.cwd = cwd
        self.popen = None
        self.starts = []  # monotonic ns of every start
        self._log = None

    def start(self):
        """Start (or start again); the log is appended to."""
        if self.alive():
            raise RuntimeError(f"{self.name} is already running")
        self._log = open(self.log_path, "ab")
        self._log.write(f"\n==== start {' '.join(self.argv)}\n".encode())
        self._log.flush()
        self.popen = subprocess.Popen(self.argv, stdout=self._log, stderr=subprocess.STDOUT,
                                      stdin=subprocess.DEVNULL, env=self.env, cwd=self.cwd,
                                      preexec_fn=_die_with_parent)
        self.starts.append(time.monotonic_ns())
        return self

    @property
    def pid(self):
        return None if self.popen is None else self.popen.pid

    def alive(self):
        return self.popen is not None and self.popen.poll() is None

    def returncode(self):
        return None if self.popen is None else self.popen.poll()

    def stop(self, timeout=5.0):
        """SIGTERM, then SIGKILL after `timeout` s; returns the exit code."""
        if self.popen is None:
            return None
        if self.alive():
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        self._close_log()
        return self.popen.returncode

    def kill9(self):
        """`kill -9` (no chance to clean up), and reap it."""
        if self.alive():
            self.popen.send_signal(signal.SIGKILL)
            self.popen.wait(5)
        self._close_log()
        return self.popen.returncode

    def _close_log(self):
        if self._log is not None:
            self._log.close()
            self._log = None

    def log_tail(self, lines=20):
        """The last `lines` lines of the log (for error messages)."""
        try:
            with open(self.log_path, "rb") as f:
                return b"\n".join(f.read().splitlines()[-lines:]).decode(errors="replace")
        except OSError:
            return ""


class ProcessGroup:
    """The children of one scenario; a context manager that stops them all."""

    def __init__(self):
        self.procs = []

    def add(self, proc):
        self.procs.append(proc)
        return proc

    def check(self, names=None):
        """Raise if a child (of `names`, default all) has exited."""
        for p in self.procs:
            if (names is None or p.name in names) and p.popen is not None and not p.alive():
                raise RuntimeError(f"{p.name} exited with code {p.returncode()}; its log "
                                   f"({p.log_path}) ends:\n{p.log_tail()}")

    def stop_all(self):
        codes = {}
        for p in reversed(self.procs):
            codes[p.name] = p.stop()
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()
