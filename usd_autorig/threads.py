"""
threads.py
----------

How many threads the solver and the delta cut may use in this process: the machine's cores,
at most 4, unless ``USD_AUTORIG_THREADS`` says otherwise. A batch sets it on each of its worker
processes, so ``--jobs`` x threads does not oversubscribe the machine.
"""

from __future__ import annotations

import os

__all__ = ["ENVIRONMENT", "solver_threads"]

#: the environment variable that sets the count
ENVIRONMENT = "USD_AUTORIG_THREADS"


def solver_threads(limit: int = 4) -> int:
    """Threads for the process's parallel array work.

    Parameters
    ----------
    limit : int
        The most the default takes (more threads than this gain nothing on the solve).

    Returns
    -------
    int
        ``USD_AUTORIG_THREADS`` when it holds a positive integer, else ``min(cores, limit)``;
        at least 1.
    """
    value = os.environ.get(ENVIRONMENT, "").strip()
    if value.isdigit() and int(value) > 0:
        return int(value)
    return max(min(os.cpu_count() or 1, limit), 1)
