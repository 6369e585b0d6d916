"""One checkpoint file per model: its kind, config, weights and metadata, checked on load."""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path
from typing import Any

import torch

from segmentation.latent import LatentConfig
from segmentation.latent_build import build_latent, latent_config, unformed_config
from segmentation.maskrcnn import ModelConfig, build_maskrcnn

FORMAT = "picksim-segmentation/1"
KINDS = {"maskrcnn": (ModelConfig, build_maskrcnn), "latent": (LatentConfig, build_latent)}
# Config fields added after checkpoints were made, with the value those checkpoints hold.
STORED_BEFORE = {"latent": {"injection": "bias"}}


class CheckpointError(ValueError):
    """A checkpoint that cannot be used, with a one-line reason."""


def save(path: str | Path, kind: str, config: ModelConfig, model: torch.nn.Module,
         meta: dict[str, Any] | None = None, half: bool = False) -> None:
    """Write atomically: a reader sees the old file or the whole new one. `half` stores
    floating-point weights as fp16 (shipped files; `load` turns them back into fp32)."""
    path = Path(path)
    weights = {name: t.half() if half and t.is_floating_point() else t
               for name, t in model.state_dict().items()}
    payload = {"format": FORMAT, "kind": kind, "config": dataclasses.asdict(config),
               **({"form": config.form} if isinstance(config, LatentConfig) else {}),
               "state_dict": weights, "meta": {**(meta or {}), "stored_as": "fp16" if half
                                               else "fp32"}}
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def quiet_load(path: str | Path) -> Any:
    """`torch.load` of plain tensors and containers, on the CPU, without torch's warning
    about a stranger's pickle header (drawn before it fails; the caller's error says it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return torch.load(path, map_location="cpu", weights_only=True)


def read(path: str | Path) -> dict[str, Any]:
    """The checked payload of a checkpoint file (format, kind, config, state_dict, meta;
    a latent model's form, in files written since forms were stored)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        payload = quiet_load(path)
    except Exception as exc:  # noqa: BLE001 - unpickling a stranger's bytes fails every way
        # (a text file ends in KeyError or IndexError, by its first character): one error
        raise CheckpointError(f"checkpoint {path} is corrupt or not a torch file "
                              f"({type(exc).__name__})") from None
    if (not isinstance(payload, dict) or payload.get("format") != FORMAT
            or not isinstance(payload.get("state_dict"), dict)):
        raise CheckpointError(f"{path} is not a picksim segmentation checkpoint")
    return payload


def load(path: str | Path, kind: str) -> tuple[torch.nn.Module, ModelConfig, dict[str, Any]]:
    """The model of a checkpoint, in eval mode; CheckpointError names what is wrong."""
    payload = read(path)
    if payload.get("kind") != kind:
        raise CheckpointError(f"{path} holds a {payload.get('kind')} model, not {kind}")
    if kind not in KINDS:
        raise CheckpointError(f"no model of kind {kind} in this version")
    config_class, builder = KINDS[kind]
    try:
        stored = {**STORED_BEFORE.get(kind, {}), **payload["config"]}
        if kind != "latent":
            config = config_class(**{k: tuple(v) if isinstance(v, list) else v
                                     for k, v in stored.items()})
        elif "form" in payload:
            config = latent_config(stored, payload["form"])
        else:
            config = unformed_config(stored)
        model = builder(config)
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{path} has an unusable model config: {exc}") from None
    weights = {name: t.float() if t.is_floating_point() else t
               for name, t in payload["state_dict"].items()}
    try:
        missing, unexpected = model.load_state_dict(weights, strict=False)
    except RuntimeError as exc:  # a weight of the wrong shape
        raise CheckpointError(f"{path} does not fit a {kind} model: "
                              f"{str(exc).splitlines()[-1].strip()}") from None
    if missing or unexpected:
        names = ", ".join((missing + unexpected)[:3])
        raise CheckpointError(f"{path} does not fit a {kind} model: {len(missing)} missing and "
                              f"{len(unexpected)} unexpected weights ({names}, ...)")
    model.eval()
    return model, config, payload.get("meta", {})
