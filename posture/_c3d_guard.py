"""Run a risky reader in a guarded child process, so a crash inside a C library becomes a CaptureError.

ezc3d can segfault on malformed files (BTKData c3d.org/sample18/bad_parameter_section.c3d when
``ignore_bad_formatting`` is on). Each call runs in a child ``fork``ed from the caller, after the
modules the child needs are imported here (so the child takes no import lock): no interpreter
start-up and no re-import of the caller's ``__main__`` (which ``spawn``/``forkserver`` would do),
so a call costs one copy-on-write fork plus pickling the result through a pipe (measured by
``tests/test_capture_c3d_guard.py`` on the shared 2-core machine: 7-20 ms for an empty call,
25-45 ms more than an in-process read for a 300 kB C3D). A crash or a hang kills only the child.
"""
from __future__ import annotations

import faulthandler
import importlib
import multiprocessing
import signal
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any, Callable

from skeletons.errors import CaptureError

#: seconds one file may take to read before the child is killed
DEFAULT_TIMEOUT_S = 60.0
_PRELOAD = ["posture._c3d", "ezc3d", "numpy"]


def _child(func: Callable[..., Any], args: tuple, conn: Connection) -> None:
    faulthandler.disable()  # a crash is reported once, by the parent, not as a dump on stderr
    try:
        conn.send(("ok", func(*args)))
    except Exception as exc:  # the library's own exceptions come back as text
        conn.send(("error", f"{type(exc).__name__}: {exc}".splitlines()[0]))
    finally:
        conn.close()


def run_guarded(func: Callable[..., Any], *args: Any, where: Path, timeout_s: float = DEFAULT_TIMEOUT_S) -> tuple[str, Any]:
    """Call ``func(*args)`` in a child process.

    Returns ``("ok", result)`` or ``("error", "<Exception>: message")`` when ``func`` raised.

    Raises
    ------
    CaptureError
        The child crashed (a signal such as SIGSEGV) or did not finish within ``timeout_s``.
    """
    for module in _PRELOAD:
        importlib.import_module(module)
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(func, args, send), daemon=True, name="posture-guarded-reader")
    child.start()
    send.close()
    try:
        if not recv.poll(timeout_s):
            child.kill()
            child.join()
            raise CaptureError(f"{where.name}: reading took more than {timeout_s:g} s and was stopped. The file is "
                               "probably corrupt; export it again, or raise the timeout if it is very large.")
        try:
            outcome = recv.recv()
        except (EOFError, OSError):
            outcome = None
    finally:
        recv.close()
    child.join(timeout=5)
    if child.is_alive():
        child.kill()
        child.join()
    if outcome is None:
        code = child.exitcode
        how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        raise CaptureError(f"{where.name}: the reader library crashed on this file ({how}); the file is probably "
                           "corrupt. Open it in Mokka or the capture software and export it again.")
    return outcome
