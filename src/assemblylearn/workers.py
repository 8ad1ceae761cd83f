"""Worker processes that end with the process that started them.

A ``ProcessPoolExecutor``'s workers outlive a parent killed by SIGKILL (or the OOM
killer): they go on computing and keep their trial stores locked, so that the next run
refuses to start. ``die_with_parent`` is the pools' initializer: on Linux the kernel sends
the worker SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere a daemon
thread notices that the parent has gone (the worker is re-parented) within a second.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent: int | None = None) -> None:
    """Make this process end when its parent does (call it first thing in a worker).

    parent: the parent's PID as the parent saw it (``initargs=(os.getpid(),)``): read in the
        worker it would already be 1 if the parent died before this ran.
    """
    parent = os.getppid() if parent is None else parent
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) == 0:
            # the kernel only signals deaths after the call: check the one before it
            if os.getppid() != parent:  # the parent died before the call
                os._exit(1)
            return

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()


def stop_process(proc: subprocess.Popen[str], grace_s: float = 10.0) -> None:
    """Stop a server started as ``proc`` by its PID: SIGTERM, then SIGKILL after
    ``grace_s``; nothing if it has ended already."""
    if proc.poll() is not None:
        return
    os.kill(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
