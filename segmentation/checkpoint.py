"""One checkpoint file per model: its kind, config, weights and metadata, checked on load."""

from __future__ import annotations

import dataclasses
import os
import pickle
from pathlib import Path
from typing import Any

import torch

from segmentation.maskrcnn import ModelConfig, build_maskrcnn

FORMAT = "picksim-segmentation/1"
BUILDERS = {"maskrcnn": build_maskrcnn}


class CheckpointError(ValueError):
    """A checkpoint that cannot be used, with a one-line reason."""


def save(path: str | Path, kind: str, config: ModelConfig, model: torch.nn.Module,
         meta: dict[str, Any] | None = None) -> None:
    """Write atomically: a reader sees the old file or the whole new one."""
    path = Path(path)
    payload = {"format": FORMAT, "kind": kind, "config": dataclasses.asdict(config),
               "state_dict": model.state_dict(), "meta": meta or {}}
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load(path: str | Path, kind: str) -> tuple[torch.nn.Module, ModelConfig, dict[str, Any]]:
    """The model of a checkpoint, in eval mode; CheckpointError names what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, ValueError, OSError) as exc:
        raise CheckpointError(f"checkpoint {path} is corrupt or not a torch file "
                              f"({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a picksim segmentation checkpoint")
    if payload.get("kind") != kind:
        raise CheckpointError(f"{path} holds a {payload.get('kind')} model, not {kind}")
    if kind not in BUILDERS:
        raise CheckpointError(f"no model of kind {kind} in this version")
    try:
        config = ModelConfig(**{k: tuple(v) if isinstance(v, list) else v
                                for k, v in payload["config"].items()})
    except TypeError as exc:
        raise CheckpointError(f"{path} has an unknown model config: {exc}") from None
    model = BUILDERS[kind](config)
    missing, unexpected = model.load_state_dict(payload["state_dict"], strict=False)
    if missing or unexpected:
        names = ", ".join((missing + unexpected)[:3])
        raise CheckpointError(f"{path} does not fit a {kind} model: {len(missing)} missing and "
                              f"{len(unexpected)} unexpected weights ({names}, ...)")
    model.eval()
    return model, config, payload.get("meta", {})
