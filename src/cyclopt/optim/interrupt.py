"""SIGTERM behaves like Ctrl-C: both raise :class:`Interrupted` (a ``KeyboardInterrupt``).

A scheduler or a container stop sends SIGTERM, whose default action ends the
process at once: no checkpoint, no resume hint, pool workers left behind. Inside
:func:`interrupt_signals` SIGINT and SIGTERM both raise :class:`Interrupted`,
which subclasses ``KeyboardInterrupt``, so every ``except KeyboardInterrupt``
(the study layer's clean exit with its resume hint, :func:`cyclopt.optim.minimize`'s
checkpoint on interruption) handles both the same way. Code that must not be
cut in half (telling the optimiser, writing a checkpoint) runs in
``guard.deferred()``: a signal arriving there is raised when it ends.

Signals can only be handled in the main thread: elsewhere (a Dask worker's
thread) :func:`interrupt_signals` changes nothing. A signal that was ignored
(``SIG_IGN``, e.g. SIGINT of a background job) stays ignored. A Python handler
installed before (e.g. the CLI's, which records that SIGTERM came to exit 143)
is called instead of raising :class:`Interrupted` directly — still only
outside ``deferred()`` blocks — and :class:`Interrupted` is raised if it
returns.

Examples
--------
>>> import os, signal
>>> with interrupt_signals():
...     try:
...         os.kill(os.getpid(), signal.SIGTERM)
...     except Interrupted as exc:
...         print(exc.signal_name, isinstance(exc, KeyboardInterrupt))
SIGTERM True
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Any, Iterator

__all__ = ["Interrupted", "InterruptGuard", "interrupt_signals"]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(KeyboardInterrupt):
    """The run was interrupted by a signal (SIGINT = Ctrl-C, or SIGTERM).

    Attributes
    ----------
    signum : int
    signal_name : str
        ``"SIGINT"`` or ``"SIGTERM"``.
    """

    def __init__(self, signum: int):
        self.signum = int(signum)
        self.signal_name = signal.Signals(self.signum).name
        super().__init__(f"interrupted by {self.signal_name}")


class InterruptGuard:
    """What :func:`interrupt_signals` yields: :meth:`deferred` holds signals back for a critical section."""

    def __init__(self, active: bool):
        self.active = active
        self._depth = 0
        self._pending: int | None = None
        self._previous: dict[int, Any] = {}

    def _handler(self, signum, frame) -> None:
        if self._depth:
            if self._pending is None:
                self._pending = signum
            return
        self._raise(signum, frame)

    def _raise(self, signum: int, frame=None) -> None:
        prev = self._previous.get(signum)
        if callable(prev) and prev is not signal.default_int_handler:
            prev(signum, frame)  # the caller's own handler decides first (it may raise its own exception)
        raise Interrupted(signum)

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """Run the block whole; a SIGINT/SIGTERM arriving meanwhile is raised at its end."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if self._depth == 0 and self._pending is not None:
            signum, self._pending = self._pending, None
            self._raise(signum)


@contextmanager
def interrupt_signals() -> Iterator[InterruptGuard]:
    """Inside the block, SIGINT and SIGTERM raise :class:`Interrupted`; the previous handlers come back after.

    Nestable. In a thread other than the main one it changes nothing (and
    ``deferred()`` defers nothing).

    Yields
    ------
    InterruptGuard
    """
    if threading.current_thread() is not threading.main_thread():
        yield InterruptGuard(active=False)
        return
    guard = InterruptGuard(active=True)
    previous: dict[int, Any] = {}
    try:
        for sig in _SIGNALS:
            if signal.getsignal(sig) is signal.SIG_IGN:
                continue
            previous[sig] = signal.signal(sig, guard._handler)
        guard._previous = dict(previous)
        yield guard
    finally:
        for signum, h in previous.items():
            signal.signal(signum, h if h is not None else signal.SIG_DFL)
