"""Ctrl-C and SIGTERM as KeyboardInterrupt, for the commands that save their work when
interrupted (`search`, `continue`, `homotopy`, `simulate`, the cluster jobs).

Python raises a signal's exception in whatever Python code the main thread runs next, and
that may be a garbage-collector callback: jax registers one (`_xla_gc_callback`), and an
exception raised in a gc callback is printed as "Exception ignored in ..." and dropped, so
the interrupt is lost and the command runs on to its end (jax-ml/jax#18246; seen here as
a `simulate --grid` sent SIGTERM that exited 0).  Within `interrupts_raised()` the handler
sees where it landed: in a gc callback it raises nothing there and sends the same signal
again a moment later, once the callback has returned.  Outside the block the handlers are
the ones it found.
"""

from __future__ import annotations

import contextlib
import gc
import os
import signal
import threading

RESEND_AFTER_S = 0.05  # a gc callback runs for microseconds to milliseconds


def _in_gc_callback(frame) -> bool:
    """Whether `frame`, or a frame it was called from, is running one of gc.callbacks."""
    codes = {getattr(cb, "__code__", None) for cb in gc.callbacks} - {None}
    while frame is not None:
        if frame.f_code in codes:
            return True
        frame = frame.f_back
    return False


def _resend(signum: int) -> None:
    timer = threading.Timer(RESEND_AFTER_S, os.kill, (os.getpid(), signum))
    timer.daemon = True  # a process that ends first has nothing left to interrupt
    timer.start()


def _interrupt(signum, frame):
    if _in_gc_callback(frame):  # raised here, it would be dropped (jax-ml/jax#18246)
        _resend(signum)
        return
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def interrupts_raised():
    """Within this block SIGTERM raises KeyboardInterrupt in the main thread, as Ctrl-C
    does, so that a terminated command saves its work; Ctrl-C too if its handler is
    Python's usual one (not if the caller ignores it or has its own).  Either is raised
    outside gc callbacks (see the module's docstring).  The previous handlers are restored
    on leaving.  Off the main thread, where signal handlers cannot be set, it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    signals = [signal.SIGTERM]
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signals.append(signal.SIGINT)
    previous = {s: signal.signal(s, _interrupt) for s in signals}
    try:
        yield
    finally:
        for s, handler in previous.items():
            # None: a handler set outside Python; the default is the closest we can restore
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
