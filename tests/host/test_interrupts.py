"""Ctrl-C is heard from the command line's first line: pressed while JAX imports (when its garbage collector's
callback runs often, and an interrupt raised inside it used to be printed as "Exception ignored" and dropped), the
command still stops with exit code 130."""

import gc
import os
import signal
import subprocess
import sys
import time

import pytest

from invpend.host.interrupts import REDELIVERY, heard_interrupts


def test_an_interrupt_that_lands_in_a_gc_callback_is_delivered_again_outside_it():
    from invpend.host import interrupts

    caught = []
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's own, whatever ran before

    def callback(phase, info):
        if phase == "start" and not caught:
            caught.append("in callback")
            signal.getsignal(signal.SIGINT)(signal.SIGINT, sys._getframe())  # as if SIGINT landed here

    with heard_interrupts():
        assert signal.getsignal(signal.SIGINT) is interrupts._interrupt
        gc.callbacks.append(callback)
        try:
            gc.collect()
        finally:
            gc.callbacks.remove(callback)
        assert caught == ["in callback"]  # not raised inside the callback: nothing for gc to swallow
        with pytest.raises(KeyboardInterrupt):  # it comes again, where it is heard
            deadline = time.monotonic() + 100 * REDELIVERY
            while time.monotonic() < deadline:  # short sleeps: a signal another thread took is run between them
                time.sleep(REDELIVERY / 4)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the caller's handler back
    signal.signal(signal.SIGINT, previous)


def test_an_interrupt_that_lands_in_a_weak_references_callback_is_delivered_again_outside_it():
    """As in a garbage collector's callback: an exception there is printed as "Exception ignored" and dropped."""
    import weakref

    class Held:
        pass

    landed = []
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    with heard_interrupts():
        cache = weakref.WeakValueDictionary()
        cache["held"] = held = Held()
        finalizer = weakref.finalize(held, lambda: (landed.append("in callback"),
                                                    signal.getsignal(signal.SIGINT)(signal.SIGINT, sys._getframe())))
        del held  # the weak references' callbacks run here
        assert landed == ["in callback"] and not finalizer.alive and "held" not in cache
        with pytest.raises(KeyboardInterrupt):
            deadline = time.monotonic() + 100 * REDELIVERY
            while time.monotonic() < deadline:
                time.sleep(REDELIVERY / 4)
    signal.signal(signal.SIGINT, previous)


READY = "import sys; from invpend.cli import main; print('ready', file=sys.stderr, flush=True); sys.exit(main())"
"""``invpend`` as its console script runs it, saying when ``main`` is about to start: before that, Python itself
imports the package (and Gymnasium, for the environment's registration), where a Ctrl-C is Python's own."""


@pytest.mark.slow
@pytest.mark.parametrize("after", [0.0, 0.3, 0.8, 1.5])
def test_ctrl_c_in_a_commands_first_seconds_stops_it(tmp_path, after):
    env = {**os.environ, "INVPEND_COMPILATION_CACHE": "off"}
    process = subprocess.Popen([sys.executable, "-c", READY, "train", "--preset", "fast", "--max-episodes", "50",
                                "--out", str(tmp_path / "run")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=env)
    assert process.stderr.readline().strip() == "ready"
    time.sleep(after)  # from main's first line on: while JAX imports, compiles, trains
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, (after, process.returncode, err[-500:])
    assert "Exception ignored" not in err
