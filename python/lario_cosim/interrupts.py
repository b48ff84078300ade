"""Ctrl-C (SIGINT) and SIGTERM in `lario-cosim`: one line on standard error, the shell's exit
status of a process ended by that signal (130 for SIGINT, 143 for SIGTERM), and nothing left
behind.

- While the command starts (its imports, the first fraction of a second), both end the process
  at once with one line (`exit_while_starting`): nothing has been made yet.
- From `raising()` on, both raise `Interrupted`, a KeyboardInterrupt, so that every `with` and
  `finally` runs: the FMU instances are freed and their extracted folders removed, and the
  command removes its unfinished run's folder before it prints its line. An exception raised
  at an arbitrary moment can be swallowed (a library's `except:`, or a C extension's module
  initialisation, as lxml's was in a test), so the signal is also recorded, and every
  `deferred()` block, the closed loop's steps and the end of the command raise again while one
  is recorded: a command once interrupted does not finish as if it had not been.
- `held()` holds them over a cleanup without raising.
- `deferred()` holds both signals over a block and raises at its `check()` calls and at its
  end: the closed loop checks between two steps (an exception raised while Python runs the
  FMU's log callback, which C calls during a doStep, is reported and dropped by ctypes), and
  the master holds them while it makes or renames a run folder.

A signal that the process was started with ignored (a background job's SIGINT) stays ignored.
Outside the main thread nothing is installed (Python runs signal handlers there only).
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Callable, Iterator

#: The signals handled, and the exit status of a command they interrupted.
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
SIGNALS = tuple(EXIT_CODES)

#: The signals received since `raising()` began, oldest first (for `checkpoint`, and for code
#: that catches KeyboardInterrupt itself and reports later, like the Monte Carlo campaign).
_received: list[int] = []


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived; `signum` says which."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def signal_of(error: BaseException | None = None) -> int:
    """The signal behind `error` (a plain KeyboardInterrupt is SIGINT), or the newest one."""
    if isinstance(error, Interrupted):
        return error.signum
    if error is None and _received:
        return _received[-1]
    return signal.SIGINT


def exit_code(error: BaseException | None = None) -> int:
    """130 for SIGINT, 143 for SIGTERM (`signal_of`)."""
    return EXIT_CODES[signal_of(error)]


def name(error: BaseException | None = None) -> str:
    """SIGINT or SIGTERM (`signal_of`)."""
    return signal.Signals(signal_of(error)).name


def _raise(signum: int, frame) -> None:
    _received.append(signum)
    raise Interrupted(signum)


def received() -> int | None:
    """The first signal received since `raising()` began, or None."""
    return _received[0] if _received else None


def checkpoint() -> None:
    """Raises `Interrupted` again when a signal was received (and its first exception was
    swallowed somewhere)."""
    if _received:
        raise Interrupted(_received[0])


def _exit_at_once(signum: int, frame) -> None:
    os.write(2, f"lario-cosim: interrupted by {signal.Signals(signum).name} while starting; nothing was "
                f"written\n".encode())
    os._exit(EXIT_CODES[signum])


def _handled() -> list[int]:
    """The signals this module may take over: not ignored, and on the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return []
    return [s for s in SIGNALS if signal.getsignal(s) is not signal.SIG_IGN]


def exit_while_starting() -> None:
    """Until `raising()`: SIGINT and SIGTERM end the process at once, with one line."""
    for signum in _handled():
        signal.signal(signum, _exit_at_once)


@contextlib.contextmanager
def raising() -> Iterator[None]:
    """Within the block SIGINT and SIGTERM raise `Interrupted`; the previous handlers are put
    back at its end, and the signals it received are forgotten (they ended its command: a later
    `deferred` or `checkpoint` in the same process, a test's or a library caller's, must not
    raise for them)."""
    previous = {s: signal.getsignal(s) for s in _handled()}
    _received.clear()
    for signum in previous:
        signal.signal(signum, _raise)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _received.clear()


def _raises(handler) -> bool:
    return handler is _raise or handler is signal.default_int_handler


@contextlib.contextmanager
def deferred() -> Iterator[Callable[[], None]]:
    """Holds SIGINT and SIGTERM (where they would raise) over the block; yields `check`, which
    raises `Interrupted` for a held or an earlier received signal (`checkpoint`), as the start
    and the end of the block do."""
    checkpoint()
    previous = {s: signal.getsignal(s) for s in _handled()}
    held = [s for s, handler in previous.items() if _raises(handler)]
    pending: list[int] = []

    def hold(signum: int, frame) -> None:
        pending.append(signum)

    def check() -> None:
        if pending:
            _received.extend(pending)
            pending.clear()
        checkpoint()

    for signum in held:
        signal.signal(signum, hold)
    try:
        yield check
    finally:
        for signum in held:
            signal.signal(signum, previous[signum])
    check()


@contextlib.contextmanager
def held() -> Iterator[None]:
    """Holds SIGINT and SIGTERM over the block and raises nothing, before or after: for the
    cleanup of a command that is already ending (a signal during it is recorded only)."""
    previous = {s: signal.getsignal(s) for s in _handled()}
    for signum in previous:
        signal.signal(signum, lambda signum, frame: _received.append(signum))
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)

