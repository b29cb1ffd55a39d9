"""Ctrl-C on the command line: exit 130 with ``shiproute: interrupted``, no traceback, no half-written file.

:func:`install_interrupt_guard` makes Ctrl-C end the command line at once,
whatever runs at the time (imports, XLA compilation, a solve): the signal
wakes a watcher thread, which waits for a rename in progress to finish,
removes the temporary files the output writers registered in
:data:`temporaries` and leaves with ``os._exit``. No KeyboardInterrupt is
ever raised, so none can be swallowed by a callback (jax's
garbage-collection hook used to swallow it and let the solve finish).

Standard library only: the package imports this module first, so that the
guard is in place within milliseconds of the program's start.
"""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading

EXIT_INTERRUPTED = 130
INTERRUPTED_MESSAGE = "shiproute: interrupted"

# Held while temporaries are renamed into place, and by the interrupt watcher
# before it exits, so that an interrupt never lands between two renames.
commit_lock = threading.RLock()
temporaries: set[str] = set()
_guard_installed = False


def _leave_interrupted() -> None:
    """Wait for a rename in progress, remove temporaries, say so, exit 130."""
    with commit_lock:
        for temporary in list(temporaries):
            try:
                os.unlink(temporary)
            except OSError:
                pass
        try:
            os.write(2, (INTERRUPTED_MESSAGE + "\n").encode())
        except OSError:
            pass
        os._exit(EXIT_INTERRUPTED)


def _watch(reader: socket.socket) -> None:
    while True:
        try:
            data = reader.recv(64)
        except InterruptedError:
            continue
        except OSError:
            return
        if not data:
            return
        if signal.SIGINT in data:
            _leave_interrupted()


def _note_interrupt(signum, frame) -> None:
    """The Python-level handler: the watcher thread does the work, so nothing is raised here."""


def install_interrupt_guard() -> bool:
    """Make Ctrl-C end this process with ``shiproute: interrupted``, exit 130, and no traceback.

    For the command line only (a process-wide change): call it from the main
    thread as early as possible. Idempotent; returns whether the guard is in
    place (False outside the main thread). Python's C-level signal handler
    writes the signal number to a wakeup socket at once, even while the main
    thread is inside a long C++ call (jax's import, XLA compilation, a
    kernel), and the watcher thread blocked on that socket exits the process.
    """
    global _guard_installed
    if _guard_installed:
        return True
    if threading.current_thread() is not threading.main_thread():
        return False
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    try:
        signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        signal.signal(signal.SIGINT, _note_interrupt)
    except (ValueError, OSError):
        reader.close()
        writer.close()
        return False
    # Kept referenced (the sockets must stay open for the life of the process).
    install_interrupt_guard.sockets = (reader, writer)
    threading.Thread(target=_watch, args=(reader,), name="shiproute-interrupt", daemon=True).start()
    _guard_installed = True
    return True


def launched_as_command_line() -> bool:
    """Whether this process is the ``shiproute`` program (console script or ``python -m shiproute_jax.cli``)."""
    program = os.path.basename(sys.argv[0]) if sys.argv else ""
    if program in ("shiproute", "shiproute.exe", "shiproute-script.py"):
        return True
    original = list(getattr(sys, "orig_argv", []))
    return any(flag == "-m" and module == "shiproute_jax.cli" for flag, module in zip(original, original[1:]))


def guard_the_command_line() -> None:
    """Install the guard when this process is the ``shiproute`` program; elsewhere (a notebook, a test) do nothing."""
    if launched_as_command_line():
        install_interrupt_guard()
