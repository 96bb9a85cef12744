"""Ctrl-C at safe points: defer SIGINT across sections that must not be torn apart.

Python raises :class:`KeyboardInterrupt` at whatever bytecode runs when SIGINT arrives.
Inside a C library's callback (Exudyn's pre-step user function) the exception is caught
and printed as a stack dump; inside h5py's object clean-up it is printed as "Exception
ignored" and *lost*, so the run carried on and exited 0. Within :func:`deferred_interrupt`
SIGINT only sets a flag; the section polls :func:`interrupt_requested` at its own safe
points (Exudyn: the next pre-step call returns ``False`` to stop the solver) and the
interrupt is raised as an ordinary :class:`KeyboardInterrupt` when the section ends.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_pending = threading.Event()
_depth = 0


def interrupt_requested() -> bool:
    """True if SIGINT arrived inside the current deferred section."""
    return _pending.is_set()


def _handler(signum: int, frame: Any) -> None:
    _pending.set()


@contextmanager
def deferred_interrupt() -> Iterator[None]:
    """Defer SIGINT for the duration of the block, then raise it as KeyboardInterrupt.

    Nested sections raise once, when the outermost ends. Outside the main thread (where
    Python cannot install signal handlers) the block runs unchanged.
    """
    global _depth
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGINT) if _depth == 0 else None
    if _depth == 0:
        _pending.clear()
        signal.signal(signal.SIGINT, _handler)
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0:
            signal.signal(signal.SIGINT, previous if previous is not None
                          else signal.default_int_handler)
            if _pending.is_set():
                _pending.clear()
                raise KeyboardInterrupt
