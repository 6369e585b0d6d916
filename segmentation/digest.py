"""The content hash of a checkpoint file, without importing torch: a run's driver names
its weights before (or without) loading them."""

from __future__ import annotations

import hashlib
from pathlib import Path


def weights_key(path: Path) -> str:
    """A short content hash of a checkpoint file: an evaluation cache or a robot run
    belongs to one weight file, not to its name."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:10]
