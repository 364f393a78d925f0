"""Ctrl-C heard wherever it comes: a SIGINT that lands while the garbage collector runs a callback (JAX registers
one, which runs often while JAX imports), a weak reference's callback or a ``__del__`` raises its KeyboardInterrupt
where Python prints "Exception ignored" and carries on; a command pressed to stop in its first seconds would then run
to its end."""

from __future__ import annotations

import gc
import os
import signal
import threading
import weakref
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["REDELIVERY", "heard_interrupts"]

REDELIVERY = 0.02
"""Seconds after which a SIGINT that landed where Python swallows exceptions is delivered again, outside it."""


def _swallowed_in(frame: FrameType | None) -> bool:
    """Whether an exception raised in ``frame`` would be swallowed: it runs inside a garbage collector's callback,
    a ``__del__`` or a weak reference's callback (the standard library's, in ``weakref``; delivering again where it
    was ordinary code there costs one redelivery)."""
    codes = {getattr(callback, "__code__", None) for callback in gc.callbacks}
    while frame is not None:
        code = frame.f_code
        if code in codes or code.co_name == "__del__" or code.co_filename == weakref.__file__:
            return True
        frame = frame.f_back
    return False


def _interrupt(signum: int, frame: FrameType | None) -> None:
    if _swallowed_in(frame):  # raised here it would be swallowed: send it again once the callback is done
        threading.Timer(REDELIVERY, os.kill, (os.getpid(), signum)).start()
        return
    raise KeyboardInterrupt


@contextmanager
def heard_interrupts() -> Iterator[None]:
    """Within the block, SIGINT raises KeyboardInterrupt in the main thread's code, never in a garbage collector's
    callback; the handler before it is restored after. Nothing changes where the block runs off the main thread or
    the handler is not Python's default (a caller's own stays)."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    previous = signal.signal(signal.SIGINT, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
