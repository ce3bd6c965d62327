"""Ctrl-C that stops a run within a second or two, whatever CasADi is doing.

CasADi turns a SIGINT that arrives inside a call into an error of that call, and CVODES
treats some of those (a failed linear-solver setup) as recoverable and goes on, so a
plain KeyboardInterrupt can be swallowed for as long as the integration lasts. The CLI
therefore installs :func:`install`: the first Ctrl-C raises KeyboardInterrupt as usual,
records that it was asked for (the simulation checks :func:`check` after every integrator
call), and arms a watchdog that ends the process with status 130 if it is still running
``grace`` seconds later. A second Ctrl-C ends it at once.

SIGTERM (what ``timeout``, systemd and ``docker stop`` send) is answered the same way,
with status 143 (128 + 15). Worker processes (:func:`worker_start`) leave both to their
parent, which ends them, and exit by themselves when the parent dies (even by SIGKILL).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Iterator
from typing import TextIO

_requested = threading.Event()
_signal: list[int] = []  # the signal that asked for the stop (SIGINT or SIGTERM)
_watchdog: list[threading.Timer] = []
_local = threading.local()  # per-thread deadline (a Monte Carlo sample's timeout)


def requested() -> bool:
    """Whether a Ctrl-C was asked for since :func:`install`.

    Returns
    -------
    bool
        True once SIGINT arrived.
    """
    return _requested.is_set()


def check() -> None:
    """Raise if the run must stop: a Ctrl-C, or this thread's :func:`deadline` passed.

    Called after every integrator call.

    Raises
    ------
    KeyboardInterrupt
        If a Ctrl-C was asked for since :func:`install`.
    TimeoutError
        If this thread's :func:`deadline` has passed.
    """
    if _requested.is_set():
        raise KeyboardInterrupt
    end = getattr(_local, "deadline", None)
    if end is not None and time.monotonic() > end:
        raise TimeoutError(f"took longer than {_local.seconds:g} s")


@contextlib.contextmanager
def deadline(seconds: float) -> Iterator[None]:
    """Within the block, :func:`check` raises TimeoutError once ``seconds`` of wall time have passed.

    Parameters
    ----------
    seconds : float
        The wall-time budget [s] (checked after every integrator call; inf = no deadline).

    Yields
    ------
    None
        While the deadline is armed (it is disarmed on leaving the block).
    """
    old = getattr(_local, "deadline", None), getattr(_local, "seconds", None)
    _local.deadline = time.monotonic() + seconds if math.isfinite(seconds) else None
    _local.seconds = seconds
    try:
        yield
    finally:
        _local.deadline, _local.seconds = old


def exit_status() -> int:
    """The exit status of a run stopped by :func:`install`'s handler: 130 (SIGINT) or 143 (SIGTERM).

    Returns
    -------
    int
        128 + the signal's number (130 when none was recorded: a KeyboardInterrupt).
    """
    return 128 + (_signal[0] if _signal else signal.SIGINT)


def stop_message() -> str:
    """The one line that reports the stop.

    Returns
    -------
    str
        ``flexarm: interrupted (Ctrl-C); stopped`` or ``flexarm: terminated (SIGTERM); stopped``.
    """
    if _signal and _signal[0] == signal.SIGTERM:
        return "flexarm: terminated (SIGTERM); stopped"
    return "flexarm: interrupted (Ctrl-C); stopped"


def _force_exit() -> None:
    with contextlib.suppress(Exception):
        sys.stderr.write(stop_message() + "\n")
        sys.stderr.flush()
    os._exit(exit_status())


def follow_parent(parent_pid: int) -> None:
    """Make this (worker) process exit when the process ``parent_pid`` dies.

    On Linux the kernel sends SIGTERM when the parent dies (``prctl(PR_SET_PDEATHSIG)``),
    whatever killed it (the OOM killer's SIGKILL included); elsewhere a daemon thread polls the
    parent's pid every half second and exits. A parent that died before this was armed is
    noticed too.

    Parameters
    ----------
    parent_pid : int
        The pid of the process that started this one.
    """
    armed = False
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(1, int(signal.SIGTERM), 0, 0, 0) == 0  # 1 = PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent_pid:
        os._exit(1)
    if not armed:

        def watch() -> None:
            while os.getppid() == parent_pid:
                time.sleep(0.5)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="flexarm-parent-watch").start()


def worker_start(parent_pid: int) -> None:
    """Initializer of a Monte Carlo worker process: follow the parent, leave Ctrl-C and SIGTERM to it.

    The worker exits when its parent dies (:func:`follow_parent`) and ignores SIGINT (a
    Ctrl-C reaches the whole process group): the parent stops the study, writes the
    completed rows and ends its workers.

    Parameters
    ----------
    parent_pid : int
        The pid of the process that started the worker.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    follow_parent(parent_pid)


_NOISE = re.compile(r"^\s*(rhs\w*|psetup|psolve|jtimes\w*|lsetup|lsolve|res\w*) failed:")


class _QuietStream:
    """sys.stderr without the lines CasADi prints when a SUNDIALS callback fails
    ("psetup failed: ...", "rhs failed: KeyboardInterrupt"): the solver retries or gives up,
    and the CLI reports the outcome once (a status, or the Ctrl-C)."""

    def __init__(self, stream):
        self._stream = stream
        self._pending = ""

    def write(self, text: str) -> int:
        # CasADi writes such a message in pieces: judge whole lines
        self._pending += text
        while "\n" in self._pending:
            line, self._pending = self._pending.split("\n", 1)
            if not _NOISE.match(line):
                self._stream.write(line + "\n")
        return len(text)

    def flush(self) -> None:
        if self._pending and "failed:" not in self._pending:
            self._stream.write(self._pending)
            self._pending = ""
        self._stream.flush()

    def __getattr__(self, name):
        return getattr(self._stream, name)


def terminal_stderr() -> TextIO:
    """sys.stderr without the filter of :func:`install`.

    A progress bar redraws its line with carriage returns, which the filter, judging whole
    lines, would hold back.

    Returns
    -------
    TextIO
        The stream underneath the filter (or sys.stderr itself if none is installed).
    """
    return sys.stderr._stream if isinstance(sys.stderr, _QuietStream) else sys.stderr


def install(grace: float = 1.5) -> None:
    """Install the SIGINT and SIGTERM handler described in the module docstring (main thread only).

    The first Ctrl-C (or SIGTERM) raises KeyboardInterrupt; a second one, or ``grace``
    seconds without the interrupt reaching the top level (:func:`handled`), ends the process
    with :func:`exit_status`.

    Parameters
    ----------
    grace : float
        Seconds the first Ctrl-C's KeyboardInterrupt has to reach the top level.
    """
    if not isinstance(sys.stderr, _QuietStream):
        sys.stderr = _QuietStream(sys.stderr)

    def handler(signum, frame):
        if _requested.is_set():
            _force_exit()
        _signal[:] = [signum]
        _requested.set()
        timer = threading.Timer(grace, _force_exit)
        timer.daemon = True
        timer.start()
        _watchdog.append(timer)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


def handled() -> None:
    """The interrupt reached the top level and is being reported: disarm the watchdog."""
    for timer in _watchdog:
        timer.cancel()
