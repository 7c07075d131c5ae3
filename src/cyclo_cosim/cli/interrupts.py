"""Ctrl-C and SIGTERM that end the process even while an FMU hangs inside a call.

Python runs a signal handler only in the main thread, between bytecodes: while the main thread
waits in an FMU's ``doStep`` (or in the C stepping loop) that never returns, a Ctrl-C or a
SIGTERM is only noted, and every further one too. So ``cyclo-cosim`` also watches the signals
from a thread: the C-level handler writes each signal's number to a pipe
(``signal.set_wakeup_fd``), and the thread reads it. Normally the main thread answers first
(``KeyboardInterrupt``/``Terminated``, the usual teardown, exit 130/143) and the thread does
nothing. When the main thread has not ended the process ``GRACE`` seconds after a SIGTERM or a
second Ctrl-C, the thread abandons it: it calls the ``on_abandon`` callbacks (``run`` writes
the failed sidecar there, as for a ``--timeout``), runs the atexit handlers (the unpacked FMUs
are removed) and ends the process with the same exit code. The calls into FMUs and the C loop
are ctypes calls, which release the GIL, so the thread runs while they hang. Only the
program itself (``cli.main()`` without arguments) watches: a caller of ``main(argv)`` in
Python keeps its process and its own signal handling.
"""
from __future__ import annotations

import os
import signal
import sys
import threading

GRACE = 0.5  # s the main thread gets to answer a SIGTERM or a second Ctrl-C on its own
LAST_WORDS_S = 0.4  # s for the sidecar and the atexit cleanup before the exit
HINT_AFTER = 1.0  # s after a first unanswered Ctrl-C: say that a second one ends the run

_abandon = []  # callables(reason) run before an abandoned process exits


def on_abandon(callback):
    """Register ``callback(reason)`` for an abandoned run; returns a function that removes
    it (call it when the work it would record is over)."""
    _abandon.append(callback)

    def remove():
        if callback in _abandon:
            _abandon.remove(callback)
    return remove


class Watch:
    """The watching thread and its pipe; ``close()`` restores the previous wakeup fd."""

    def __init__(self):
        self._r, self._w = os.pipe()
        os.set_blocking(self._w, False)
        self._old_fd = signal.set_wakeup_fd(self._w, warn_on_full_buffer=False)
        self._closed = threading.Event()
        self._ints = 0
        threading.Thread(target=self._watch, name="cyclo-cosim-signals", daemon=True).start()

    def close(self):
        self._closed.set()
        try:
            signal.set_wakeup_fd(self._old_fd)
        except ValueError:
            pass
        os.close(self._w)  # the reader sees end of file and ends

    def _watch(self):
        while True:
            try:
                data = os.read(self._r, 64)
            except OSError:
                data = b""
            if not data or self._closed.is_set():
                os.close(self._r)
                return
            for signum in data:
                if signum == signal.SIGTERM:
                    self._later(GRACE, 128 + signal.SIGTERM, "SIGTERM")
                elif signum == signal.SIGINT:
                    self._ints += 1
                    if self._ints == 1:
                        hint = threading.Timer(HINT_AFTER, self._hint)
                        hint.daemon = True
                        hint.start()
                    else:
                        self._later(GRACE, 130, "a second Ctrl-C")

    def _hint(self):
        if not self._closed.is_set() and self._ints == 1:
            print("cyclo-cosim: waiting for an FMU call to return; Ctrl-C again to abandon "
                  "the run", file=sys.stderr, flush=True)

    def _later(self, delay, code, what):
        t = threading.Timer(delay, self._abandon_run, args=(code, what))
        t.daemon = True
        t.start()

    def _abandon_run(self, code, what):
        if self._closed.is_set():
            return
        reason = (f"interrupted: {what}, and the run did not end within {GRACE:g} s (an FMU "
                  "call that does not return); run abandoned")
        print(f"cyclo-cosim: {what}: the process did not end within {GRACE:g} s; abandoning "
              "it", file=sys.stderr, flush=True)

        def last_words():  # the failed sidecar, then the atexit cleanup (unpacked FMUs)
            for callback in list(_abandon):
                try:
                    callback(reason)
                except BaseException as err:  # the exit must happen whatever this does
                    print(f"cyclo-cosim: {err}", file=sys.stderr)
            import atexit
            atexit._run_exitfuncs()

        # bounded: a handler that waits for the stuck main thread must not keep us alive
        t = threading.Thread(target=last_words, daemon=True)
        t.start()
        t.join(LAST_WORDS_S)
        flush_and_exit(code)


def _forget_in_child():
    """A forked child (``--timeout``, a sweep worker) must not write into the parent's pipe:
    the parent would count the child's Ctrl-C as its own second one."""
    _abandon.clear()
    try:
        signal.set_wakeup_fd(-1)
    except ValueError:  # forked from a thread other than the main one
        pass


os.register_at_fork(after_in_child=_forget_in_child)


def flush_and_exit(code):
    """Flush stdout and stderr (whatever state they are in) and end the process now, without
    the interpreter's teardown: for an exit after Ctrl-C/SIGTERM, whose cleanup has run."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    os._exit(code)
