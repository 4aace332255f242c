"""Worker processes end with their parent (issue 25, item 12).

A ``ProcessPoolExecutor`` worker whose parent is killed (SIGKILL: no cleanup runs) would go on
with its job for minutes, writing into a staging directory nobody will use, and keep
multiprocessing's resource tracker alive.  :func:`exit_with_parent` is the pool's
``initializer``: a daemon thread of the worker looks at its parent's pid every :data:`POLL_S`
seconds and exits the worker when it changed (the worker was re-parented: its parent is gone).
(Not ``prctl(PR_SET_PDEATHSIG)``: it fires when the parent *thread* that started the worker ends,
which for an executor is not the parent process.)
"""
from __future__ import annotations

import os
import threading

__all__ = ["exit_with_parent", "POLL_S"]

#: Seconds between two looks at the parent's pid (the portable fallback).
POLL_S = 0.5


def exit_with_parent(parent_pid: int) -> None:
    """Make this (worker) process exit when the process ``parent_pid`` is gone.

    Parameters
    ----------
    parent_pid : int
        The pid of the process that started this one (``os.getpid()`` there).

    Returns
    -------
    None
        Nothing: a daemon thread polls the parent and ends this process (exit 1) when it is gone.
    """
    if os.getppid() != parent_pid:          # the parent died before we got here
        os._exit(1)

    def watch():
        while True:
            threading.Event().wait(POLL_S)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="fnnsmc-exit-with-parent", daemon=True).start()
