"""The solver's thread count: the cores (at most 4) unless ``USD_AUTORIG_THREADS`` says otherwise."""

from __future__ import annotations

import os

from usd_autorig.threads import ENVIRONMENT, solver_threads


def test_solver_threads_from_the_environment(monkeypatch):
    monkeypatch.delenv(ENVIRONMENT, raising=False)
    assert solver_threads() == min(os.cpu_count() or 1, 4)
    assert solver_threads(limit=1) == 1
    monkeypatch.setenv(ENVIRONMENT, "3")
    assert solver_threads() == 3
    for junk in ("0", "-2", "two", ""):
        monkeypatch.setenv(ENVIRONMENT, junk)
        assert solver_threads() == min(os.cpu_count() or 1, 4)
