"""Signals handled as Ctrl-C: SIGTERM and SIGHUP raise a :class:`KeyboardInterrupt` that names them.

Every command ends on such an interrupt with one line and exit code ``128 + signum``, after its
``finally`` clauses ran (a compilation's temporary files removed, a study's finished rows kept, a
notebook left as it was).  A signal the process was started ignoring stays ignored: under
``nohup`` (SIGHUP ignored) a long study outlives the terminal it was started from, as the user
asked.  The command line (:mod:`~mpcgraph_lib.cli`), the Monte Carlo studies
(:mod:`~mpcgraph_lib.montecarlo`) and the notebook runner (:mod:`~mpcgraph_lib.reproduce`) use this
one mechanism, each with its own subclass of :class:`Interrupted`.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

__all__ = ["Interrupted", "signals_interrupt", "raised_by_signals", "STOP_SIGNALS"]

#: The signals that stop a command: Ctrl-C, a kill, a closed terminal.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """A command stopped by a signal.

    Parameters
    ----------
    signum : int
        The signal's number (``signal.SIGINT``, ``SIGTERM`` or ``SIGHUP``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def signals_interrupt(
    raises: type[Interrupted] = Interrupted, signals: tuple[int, ...] = (signal.SIGTERM, signal.SIGHUP)
) -> Iterator[None]:
    """Within the block, each of ``signals`` raises ``raises(signum)`` in the main thread.

    Signals the process ignores at the start stay ignored; the previous handlers come back at
    the end.  In another thread (where signals never arrive) the block runs unchanged.

    Parameters
    ----------
    raises : type, optional
        The :class:`Interrupted` subclass raised.
    signals : tuple of int, optional
        The signals handled (default SIGTERM and SIGHUP; SIGINT already raises
        :class:`KeyboardInterrupt`).

    Yields
    ------
    None
    """

    def stop(signum: int, frame: Any) -> None:
        raise raises(signum)

    with _handlers_replaced(signals, lambda handler: None if handler is signal.SIG_IGN else stop):
        yield


@contextmanager
def raised_by_signals(signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[list[BaseException]]:
    """Within the block, keep every exception that a handler of ``signals`` raises.

    The handlers run as before (Ctrl-C still raises :class:`KeyboardInterrupt` at once); the
    yielded list also receives what they raised.  Code that calls into libraries which may catch
    the exception and report a failed call instead (a closed loop would then go on with failed
    solves) can so tell, after the block, that it was interrupted although no exception reached
    it, and raise the kept one.  In another thread, and for a signal ignored or left to its
    default action, nothing changes.

    Parameters
    ----------
    signals : tuple of int, optional
        The signals watched (default :data:`STOP_SIGNALS`).

    Yields
    ------
    list of BaseException
        The exceptions the handlers raised, in order.
    """
    raised: list[BaseException] = []

    def watched(handler: Any) -> Any:
        if not callable(handler):  # SIG_IGN, SIG_DFL or a handler not set from Python
            return None

        def run(signum: int, frame: Any) -> None:
            try:
                handler(signum, frame)
            except BaseException as exc:
                raised.append(exc)
                raise

        return run

    with _handlers_replaced(signals, watched):
        yield raised


@contextmanager
def _handlers_replaced(signals: tuple[int, ...], replace: Callable[[Any], Any]) -> Iterator[None]:
    """Within the block, each of ``signals`` gets the handler ``replace(current handler)``
    (``None``: left as it is); the previous handlers come back at the end.  In another thread
    than the main one (where signals never arrive and handlers cannot be set) nothing changes."""
    old: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for s in signals:
            new = replace(signal.getsignal(s))
            if new is not None:
                old[s] = signal.signal(s, new)
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
