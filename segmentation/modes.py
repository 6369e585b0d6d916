"""How a latent model's K samples become one answer, and the checks of those settings,
written once: the CLI, the benchmark run, the segmenter and the post-processing all use
them. Free of torch, so that the command line can read the names before anything loads."""

from __future__ import annotations

# "confidence": p-confidence masks (high precision); "mean": the prior mean, one decode;
# "union": Union-NMS (high recall). The first is the default.
LATENT_MODES = ("confidence", "mean", "union")


def check_mode(mode: str) -> None:
    if mode not in LATENT_MODES:
        raise ValueError(f"unknown mode {mode!r}; choose from {', '.join(LATENT_MODES)}")


def check_confidence(p: float) -> None:
    """A confidence level p: the share of samples a pixel must be in, in (0, 1]."""
    if not 0.0 < p <= 1.0:
        raise ValueError(f"p must lie in (0, 1], got {p}")
