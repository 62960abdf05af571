"""What every worker process of nhstudy does first: end with the process that started it."""

from __future__ import annotations

import contextlib
import os
import threading
import time


def die_with_parent(parent: int) -> None:
    """In each worker: end when the main process ends, however it ends (kill -9 included), so no
    worker goes on holding the output files and the caller's stdout. Linux tells the worker at
    once (PR_SET_PDEATHSIG); elsewhere a thread notices that the parent has changed."""
    import signal
    import sys

    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):  # no prctl: the thread below still watches
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the main process handles ^C for the run

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
