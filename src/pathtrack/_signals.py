"""Signals: SIGTERM ends a command as Ctrl-C does, and no interrupt is lost.

Some libraries the viewer imports (trimesh, through Pinocchio's meshcat loader) catch
``BaseException`` around optional imports, so a Ctrl-C that lands during their import
is swallowed and the command goes on. :func:`deferred_signals` holds SIGINT and SIGTERM
over such a block and delivers them when it ends.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

_HELD = (signal.SIGINT, signal.SIGTERM)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def interrupt(signum: int, frame: Any) -> None:
    """A signal handler that raises KeyboardInterrupt (SIGTERM then ends like Ctrl-C:
    ``finally`` blocks run, servers are stopped, no half-written file is left)."""
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (no-op outside the main thread)."""
    if not _in_main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT and SIGTERM over the block; deliver them, once each, after it."""
    if not _in_main_thread():
        yield
        return
    caught: list[int] = []
    previous = {signum: signal.signal(signum, lambda s, f: caught.append(s)) for signum in _HELD}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        for signum in dict.fromkeys(caught):
            signal.raise_signal(signum)
