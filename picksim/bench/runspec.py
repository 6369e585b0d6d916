"""What a benchmark run follows from, kept light: the parser reads its defaults.

A `RunSpec` names the model, holds the options that model reads (its registry entry's
class, `picksim.bench.run_options`) and what every run has (erosion, weights, seed,
length). It is a plain value: making one imports nothing; options left None are the
model's defaults, filled in by `resolved` (which looks the model up, and so may import a
user's plug-in) when a run, a policy or run.json needs them. run.json stores it nested
(`to_dict`); `from_dict` also reads the flat form of protocol 2.4 and older, so their
folders resume and compare as before.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from picksim.bench.policy import Rules
from picksim.bench.registry import resolve
from picksim.bench.run_options import split_fields
from picksim.errors import UsageError


@dataclass(frozen=True)
class RunSpec:
    """Everything a run follows from; written to run.json and into its summary."""

    model: str = "oracle"
    options: Any = None  # the model's options (its entry's class); None: that class's defaults
    erode: int = 0
    weights: str | None = None
    seed: int = 0
    grasps: int = 200
    max_picks: int = 30  # per episode
    max_misses_in_a_row: int = 3

    def resolved(self) -> RunSpec:
        """This spec with its options filled: the model's defaults where none were given
        (an unknown name or a broken plug-in is a usage error)."""
        if self.options is not None:
            return self
        return dataclasses.replace(self, options=resolve(self.model).options())

    @property
    def rules(self) -> Rules:
        """How its episodes are played (`picksim.bench.harness.play_episode`)."""
        return Rules(self.seed, self.max_picks, self.max_misses_in_a_row)

    @classmethod
    def from_fields(cls, refuse_stray: bool = True, **fields: Any) -> RunSpec:
        """A spec from flat field names (`model="latent", p=0.9, erode=2`), as the CLI, the
        named runs and the regression baseline write them; an option the model does not
        read is a usage error unless not `refuse_stray`."""
        model = fields.pop("model", cls.model)
        options_class = resolve(model).options
        options, rest = split_fields(options_class, fields,
                                     refuse_for=model if refuse_stray else None)
        known = {f.name for f in dataclasses.fields(cls)} - {"model", "options"}
        unknown = sorted(set(rest) - known)
        if unknown:
            raise UsageError(f"{', '.join(unknown)}: not a run setting (known: "
                             f"{', '.join(sorted(known))} and the model's options)")
        return cls(model=model, options=options, **rest)

    @classmethod
    def from_dict(cls, stored: dict[str, Any]) -> RunSpec:
        """The spec of a run.json's "run": nested (`to_dict`), or flat (protocol 2.4 and
        older, every option of every model stored: those the model does not read are
        dropped)."""
        if "options" not in stored:
            return cls.from_fields(refuse_stray=False, **stored)
        rest = {k: v for k, v in stored.items() if k != "options"}
        return cls.from_fields(**rest, **stored["options"])

    def to_dict(self) -> dict[str, Any]:
        """The run.json form: the model, its options nested, then the run's settings."""
        return {"model": self.model, "options": dataclasses.asdict(self.resolved().options),
                **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                   if f.name not in ("model", "options")}}

    def validate(self) -> None:
        entry = resolve(self.model)
        options = self.resolved().options
        if type(options) is not entry.options:  # exact: a plug-in's class extends the latent's
            raise UsageError(f"--model {self.model} reads {entry.options.__name__}, not "
                             f"{type(options).__name__}")
        options.validate()
        if self.erode and entry.plans:
            raise UsageError(f"--erode applies to masks, and --model {self.model} plans "
                             "without masks")
        for name in ("grasps", "max_picks", "max_misses_in_a_row"):
            if getattr(self, name) < 1:
                raise UsageError(f"--{name} must be at least 1, got {getattr(self, name)}")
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
