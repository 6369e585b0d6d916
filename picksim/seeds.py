"""How one run seed becomes the seeds of its parts: every stream is a SeedSequence of the
seed and the part's keys, so a part's draws depend only on its own keys (not on which
worker made it, nor in which order).

The streams in use: a data set's scene i, `[seed, i, DATASET_STREAM]`
(picksim.sim.dataset); episode e of a run, `[seed, e]` (picksim.bench.harness); drop
attempt a of a tote, `[tote seed, a]`, its sensor noise, `[tote seed, a, 1]`
(picksim.sim.scene), and the film creases of its bag i, `[tote seed, a, 2, i]`
(picksim.robot.picking). Segmenters seed by an observation's bytes (segmentation.inference).
"""

from __future__ import annotations

import numpy as np


def child_seed(*keys: int) -> int:
    """A 32-bit seed for the part named by `keys`."""
    return int(np.random.SeedSequence(list(keys)).generate_state(1)[0])


def child_rng(*keys: int) -> np.random.Generator:
    """A generator for the part named by `keys`."""
    return np.random.default_rng(np.random.SeedSequence(list(keys)))
