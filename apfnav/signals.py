"""SIGTERM and SIGHUP take the same path as SIGINT (Ctrl-C).

Inside :func:`interrupt_on_signals` those signals raise :class:`SignalInterrupt`,
a :class:`KeyboardInterrupt`, in the main thread: the session loop's existing
``except KeyboardInterrupt`` stops the wheels and writes the outputs with
``interrupted: true``, whichever signal ended it. The previous handlers are
restored on exit. Outside the main thread (where Python cannot install
handlers) the context manager does nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator, Sequence

DEFAULT_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGTERM, signal.SIGHUP)


class SignalInterrupt(KeyboardInterrupt):
    """A termination signal turned into a KeyboardInterrupt.

    Attributes
    ----------
    signum: the signal number; signal_name: e.g. ``"SIGTERM"``.
    """

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        self.signal_name = signal.Signals(signum).name
        super().__init__(self.signal_name)


def _raise(signum: int, frame: object) -> None:
    raise SignalInterrupt(signum)


@contextlib.contextmanager
def interrupt_on_signals(signals: Sequence[signal.Signals] = DEFAULT_SIGNALS
                         ) -> Iterator[None]:
    """Raise :class:`SignalInterrupt` on each of ``signals`` while the block runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise) for s in signals}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
