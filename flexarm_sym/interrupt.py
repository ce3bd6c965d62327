"""Ctrl-C that stops a run within a second or two, whatever CasADi is doing.

CasADi turns a SIGINT that arrives inside a call into an error of that call, and CVODES
treats some of those (a failed linear-solver setup) as recoverable and goes on, so a
plain KeyboardInterrupt can be swallowed for as long as the integration lasts. The CLI
therefore installs :func:`install`: the first Ctrl-C raises KeyboardInterrupt as usual,
records that it was asked for (the simulation checks :func:`check` after every integrator
call), and arms a watchdog that ends the process with status 130 if it is still running
``grace`` seconds later. A second Ctrl-C ends it at once.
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


def _force_exit() -> None:
    sys.stderr.write("flexarm: interrupted (Ctrl-C); stopped\n")
    sys.stderr.flush()
    os._exit(130)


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
    """Install the SIGINT handler described in the module docstring (main thread only).

    The first Ctrl-C raises KeyboardInterrupt; a second one, or ``grace`` seconds without
    the interrupt reaching the top level (:func:`handled`), ends the process.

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
        _requested.set()
        timer = threading.Timer(grace, _force_exit)
        timer.daemon = True
        timer.start()
        _watchdog.append(timer)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, handler)


def handled() -> None:
    """The interrupt reached the top level and is being reported: disarm the watchdog."""
    for timer in _watchdog:
        timer.cancel()
