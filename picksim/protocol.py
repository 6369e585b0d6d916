"""The version of the benchmark's rules (docs/PROTOCOL.md); raise it when a rule changes,
and the named runs that its tables and the CI regression are made of."""

from __future__ import annotations

from typing import Any

PROTOCOL_VERSION = "2.4"

# Run names of the robot table, the regression baseline and `picksim regress --models`:
# name -> the flat fields that make it (RunSpec.from_fields; seed and attempts come from the
# table or set).
NAMED_RUNS: dict[str, dict[str, Any]] = {
    "oracle": {"model": "oracle"},
    "oracle-merge": {"model": "oracle-merge", "merge": 1.0},  # every touching pair merged
    "maskrcnn": {"model": "maskrcnn"},
    "maskrcnn-erode2": {"model": "maskrcnn", "erode": 2},
    "maskrcnn-erode3": {"model": "maskrcnn", "erode": 3},
    "maskrcnn-matched": {"model": "maskrcnn-matched"},
    "maskrcnn-matched-erode2": {"model": "maskrcnn-matched", "erode": 2},
    "latent-p0.9": {"model": "latent", "mode": "confidence", "p": 0.9},
    "latent-mean": {"model": "latent", "mode": "mean"},
    "latent-shared-p0.9": {"model": "latent-shared", "mode": "confidence", "p": 0.9},
    "latent-conv-p0.9": {"model": "latent-conv", "mode": "confidence", "p": 0.9},
    "latent-conv-zero-p0.9": {"model": "latent-conv-zero", "mode": "confidence", "p": 0.9},
    "latent-coords-p0.9": {"model": "latent-coords", "mode": "confidence", "p": 0.9},
    "latent-placed-p0.9": {"model": "latent-placed", "mode": "confidence", "p": 0.9},
    "latent-spatial-p0.9": {"model": "latent-spatial", "mode": "confidence", "p": 0.9},
}
