"""The options a run's model reads, one small class per kind of model: a `RunSpec` holds
the one its model's registry entry names, so a MaskRCNN run carries no confidence level
and an oracle run no sample count.

Every field name is unique across the classes, so the flat field names (`p=0.9`,
`merge=1.0`) of the CLI, the named runs and the regression baseline say unambiguously
which option they set (`split_fields`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from picksim.errors import UsageError
from segmentation.modes import LATENT_MODES, check_confidence, check_mode


def usage_check(check, value, flag: str = "") -> None:
    """segmentation's own check of a run option, as a usage error (`flag`: "--" where its
    message names the option, "p must ..." becoming "--p must ...")."""
    try:
        check(value)
    except ValueError as exc:
        raise UsageError(f"{flag}{exc}") from None


@dataclass(frozen=True)
class NoOptions:
    """A model that reads no run option (the oracle, MaskRCNN, the learned policy)."""

    def validate(self) -> None:
        """Nothing to check."""


@dataclass(frozen=True)
class SampleOptions:
    """A latent model's: how its K prior samples become one set of masks."""

    mode: str = LATENT_MODES[0]  # "confidence", "mean" (no samples) or "union"
    p: float = 0.9  # the confidence level of "confidence"
    samples: int = 16  # K

    # The fields each mode reads: the prior mean draws no samples, Union-NMS has no level.
    MODE_FIELDS = {"confidence": ("p", "samples"), "mean": (), "union": ("samples",)}

    def validate(self) -> None:
        usage_check(check_mode, self.mode)
        usage_check(check_confidence, self.p, flag="--")
        if self.samples < 1:
            raise UsageError(f"--samples must be at least 1, got {self.samples}")

    @classmethod
    def refuse_unread(cls, given: set[str], mode: str) -> None:
        """A usage error for a field `given` that `mode` does not read (no flag is silently
        ignored)."""
        for name in ("p", "samples"):
            if name in given and name not in cls.MODE_FIELDS.get(mode, ()):
                raise UsageError(f"--{name} does not apply to --mode {mode}")


@dataclass(frozen=True)
class MergeOptions:
    """The merged oracle's: the probability that a touching pair is merged."""

    merge: float = 1.0

    def validate(self) -> None:
        if not 0.0 <= self.merge <= 1.0:
            raise UsageError(f"--merge must lie in [0, 1], got {self.merge}")


@dataclass(frozen=True)
class BleedOptions:
    """The bled oracle's: the pixels every mask grows over its neighbours."""

    bleed: int = 2

    def validate(self) -> None:
        if self.bleed < 1:
            raise UsageError(f"--px must be at least 1, got {self.bleed}")


@dataclass(frozen=True)
class PluginOptions(SampleOptions):
    """A user's model: its factory reads whichever of these it means."""

    merge: float = 1.0
    bleed: int = 2

    def validate(self) -> None:
        super().validate()
        MergeOptions(self.merge).validate()
        BleedOptions(self.bleed).validate()


def field_names(options_class: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(options_class))


def split_fields(options_class: type, fields: dict[str, Any], refuse_for: str | None = None
                 ) -> tuple[Any, dict[str, Any]]:
    """`options_class`'s options from the flat `fields`, and the fields left over. Another
    class's option is a usage error where `refuse_for` names the model, and dropped
    otherwise (a run.json of protocol 2.4 and older stored every option of every model)."""
    mine = field_names(options_class)
    every = {n for c in OPTION_CLASSES for n in field_names(c)}
    stray = sorted(n for n in fields if n in every and n not in mine)
    if refuse_for is not None and stray:
        raise UsageError(f"{', '.join(stray)}: not an option of --model {refuse_for} (it "
                         f"reads {', '.join(mine) or 'none'})")
    options = options_class(**{n: v for n, v in fields.items() if n in mine})
    return options, {n: v for n, v in fields.items() if n not in every}


OPTION_CLASSES = (NoOptions, SampleOptions, MergeOptions, BleedOptions, PluginOptions)
