"""What a benchmark run follows from, kept light: the parser reads its defaults."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from picksim.bench.registry import MODES, resolve
from picksim.errors import UsageError
from segmentation.modes import check_confidence, check_mode


def usage_check(check, value, flag: str = "") -> None:
    """segmentation's own check of a run option, as a usage error (`flag`: "--" where its
    message names the option, "p must ..." becoming "--p must ...")."""
    try:
        check(value)
    except ValueError as exc:
        raise UsageError(f"{flag}{exc}") from None


@dataclass(frozen=True)
class RunSpec:
    """Everything a run follows from; written to run.json and into its summary."""

    model: str = "oracle"
    mode: str = "confidence"
    p: float = 0.9
    samples: int = 16
    erode: int = 0
    merge: float = 1.0  # oracle-merge: probability that a touching pair is merged
    bleed: int = 2  # oracle-bleed: pixels every mask grows over its neighbours
    weights: str | None = None
    seed: int = 0
    grasps: int = 200
    max_picks: int = 30  # per episode
    max_misses_in_a_row: int = 3

    def validate(self) -> None:
        entry = resolve(self.model)  # an unknown name or a broken plug-in is a usage error
        usage_check(check_mode, self.mode)
        if self.mode != MODES[0] and self.mode not in entry.modes:
            raise UsageError(f"--mode applies to --model latent only, not {self.model}")
        usage_check(check_confidence, self.p, flag="--")
        if not 0.0 <= self.merge <= 1.0:
            raise UsageError(f"--merge must lie in [0, 1], got {self.merge}")
        if self.bleed < 1:
            raise UsageError(f"--px must be at least 1, got {self.bleed}")
        for name in ("samples", "grasps", "max_picks", "max_misses_in_a_row"):
            if getattr(self, name) < 1:
                raise UsageError(f"--{name} must be at least 1, got {getattr(self, name)}")
        if self.erode and entry.plans:
            raise UsageError(f"--erode applies to masks, and --model {self.model} plans "
                             "without masks")
        for name in ("erode", "seed"):
            if getattr(self, name) < 0:
                raise UsageError(f"--{name} must be non-negative, got {getattr(self, name)}")

    @property
    def label(self) -> str:
        """How the run appears in tables: 'oracle', 'latent confidence p=0.9 K=16', ...; a
        run on weights other than the shipped ones names their file."""
        text = resolve(self.model).label(self)
        text += f" erode={self.erode}px" if self.erode else ""
        return text + (f" ({Path(self.weights).name})" if self.weights else "")
