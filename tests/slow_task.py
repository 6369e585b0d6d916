"""A task list whose task 7 waits for a marker a later task leaves: a pool that holds a task
back behind a slow one lets task 7 time out (tests of the local and Ray backends)."""

from __future__ import annotations

import time
from pathlib import Path

SLOW = 7
WAIT_S = 20.0


def wait_for_a_later_task(marker: Path, leaver: int, i: int) -> object:
    """Task `leaver` leaves the marker; task SLOW waits up to WAIT_S for it and returns
    whether it came; every other task returns its number."""
    if i == leaver:
        marker.touch()
    if i == SLOW:
        deadline = time.monotonic() + WAIT_S
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        return marker.exists()
    return i


def expected(tasks: int) -> list[object]:
    """What a pool that never holds a task back returns."""
    return [True if i == SLOW else i for i in range(tasks)]
