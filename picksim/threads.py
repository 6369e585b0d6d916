"""How many torch threads a worker runs, chosen by the user, never by the core count.

Two workers on two cores that each take two threads fight over four: with the other core
busy, MaskRCNN's predict took 1.6-1.8 s instead of 0.075 s on one thread. So a worker runs
one thread unless the user says otherwise, by `--threads` or by `OMP_NUM_THREADS`.
"""

from __future__ import annotations

import os

from picksim.errors import UsageError

THREADS_ENV = "OMP_NUM_THREADS"


def torch_threads(given: int | None = None) -> int:
    """`given` (--threads), else the user's OMP_NUM_THREADS, else 1; bad values are usage
    errors naming where they came from."""
    if given is not None:
        if given < 1:
            raise UsageError(f"--threads must be at least 1, got {given}")
        return given
    text = os.environ.get(THREADS_ENV, "").strip()
    if not text:
        return 1
    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"{THREADS_ENV} must be a whole number, got {text!r}") from None
    if value < 1:
        raise UsageError(f"{THREADS_ENV} must be at least 1, got {value}")
    return value


def set_torch_threads(given: int | None = None) -> int:
    """Set this process up for torch work: its threads by `torch_threads`, and a heap that
    keeps freed blocks for the next pass (`segmentation.heap`); returns the threads set."""
    import torch

    from segmentation.heap import keep_freed_memory

    threads = torch_threads(given)
    torch.set_num_threads(threads)
    keep_freed_memory()
    return threads
