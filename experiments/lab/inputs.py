"""The data sets and checkpoints an experiment reads: opened, or a UsageError naming what
to make first (the script ends it as one line and exit 2, `picksim.errors.run_script`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from picksim.errors import UsageError

if TYPE_CHECKING:
    import torch

    from segmentation.data import ToteDataset

# The protocol's SimApparel-5K (the paper's split sizes plus a test split of its own), where
# README's command writes it; experiment scripts read it unless given --data.
DATA_SET = "data/a23"
GENERATE_DATA_SET = ("picksim generate --scenes 5124 --split train=4198,val=463,test=463 "
                     f"--out {DATA_SET} --workers 2")
# Totes whose two-pack question is one per tote (experiments/results/README.md, "One z per
# tote"), where the measurements of a global z read them.
TWO_PACK_DATA_SET = "data/a23t"
GENERATE_TWO_PACK_DATA_SET = ("picksim generate --scenes 2400 --split train=2000,val=200,test=200 "
                              f"--out {TWO_PACK_DATA_SET} --workers 2 "
                              "--config assets/totes/two_pack_totes.json")


def open_data_set(path: str, split: str) -> ToteDataset:
    """A split of a data set, or a UsageError naming what to make first: what every
    experiment script says when its data set is missing or malformed."""
    from segmentation.data import DataError, ToteDataset  # torch: only for scripts that read data

    try:
        return ToteDataset(path, split)
    except DataError as exc:
        raise UsageError(f"{exc}; make the data set first: `{GENERATE_DATA_SET}`") from None


def open_two_pack_data_set(path: str, split: str) -> ToteDataset:
    """A split of a data set whose packs are decided once per tote, or a UsageError naming
    the command that makes one."""
    dataset = open_data_set(path, split)
    if dataset.info["scene_config"].get("joined_pair_scope") != "tote":
        raise UsageError(f"{path} decides packs per pair, not per tote; make the data set "
                         f"first: `{GENERATE_TWO_PACK_DATA_SET}`")
    return dataset


def open_model(path: str, kind: str) -> torch.nn.Module:
    """The model of a checkpoint of `kind` ("maskrcnn" or "latent"), or a UsageError
    naming what is wrong with `path` (missing, corrupt, another kind)."""
    from segmentation.checkpoint import CheckpointError, load

    try:
        return load(path, kind)[0]
    except CheckpointError as exc:
        raise UsageError(str(exc)) from None


def open_global_latent(path: str) -> torch.nn.Module:
    """A latent model with the paper's one z per image, or a UsageError naming what is
    wrong with `path` (missing, corrupt, another kind, a spatial z)."""
    from segmentation.latent import LatentEncoder

    model = open_model(path, "latent")
    if not isinstance(model.encoder, LatentEncoder):
        raise UsageError(f"{path} has no global z")
    return model
