"""The version of the benchmark's rules (docs/PROTOCOL.md); raise it when a rule changes,
and the named runs that its tables and the CI regression are made of."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import torch

    from segmentation.data import ToteDataset

PROTOCOL_VERSION = "2.3"

# Run names of the robot table, the regression baseline and `picksim regress --models`:
# name -> the RunSpec fields that make it (seed and attempts come from the table or set).
NAMED_RUNS: dict[str, dict[str, Any]] = {
    "oracle": {"model": "oracle"},
    "oracle-merge": {"model": "oracle-merge", "merge": 1.0},  # every touching pair merged
    "maskrcnn": {"model": "maskrcnn"},
    "maskrcnn-erode3": {"model": "maskrcnn", "erode": 3},
    "latent-p0.9": {"model": "latent", "mode": "confidence", "p": 0.9},
    "latent-mean": {"model": "latent", "mode": "mean"},
}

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


def open_data_set(path: str, split: str, script: str) -> ToteDataset:
    """A split of a data set, or one line naming what to make first and exit 2: what
    every experiment script does when its data set is missing or malformed."""
    from segmentation.data import DataError, ToteDataset  # torch: only for scripts that read data

    try:
        return ToteDataset(path, split)
    except DataError as exc:
        print(f"{script}: {exc}; make the data set first: `{GENERATE_DATA_SET}`",
              file=sys.stderr)
        sys.exit(2)


def open_two_pack_data_set(path: str, split: str, script: str) -> ToteDataset:
    """A split of a data set whose packs are decided once per tote, or one line naming the
    command that makes one and exit 2."""
    dataset = open_data_set(path, split, script)
    if dataset.info["scene_config"].get("joined_pair_scope") != "tote":
        print(f"{script}: {path} decides packs per pair, not per tote; make the data set "
              f"first: `{GENERATE_TWO_PACK_DATA_SET}`", file=sys.stderr)
        sys.exit(2)
    return dataset


def open_model(path: str, kind: str, script: str) -> torch.nn.Module:
    """The model of a checkpoint of `kind` ("maskrcnn" or "latent"), or one line naming
    what is wrong with `path` (missing, corrupt, another kind) and exit 2."""
    from segmentation.checkpoint import CheckpointError, load

    try:
        return load(path, kind)[0]
    except CheckpointError as exc:
        print(f"{script}: {exc}", file=sys.stderr)
        sys.exit(2)


def open_global_latent(path: str, script: str) -> torch.nn.Module:
    """A latent model with the paper's one z per image, or one line naming what is wrong
    with `path` (missing, corrupt, another kind, a spatial z) and exit 2."""
    from segmentation.latent import LatentEncoder

    model = open_model(path, "latent", script)
    if not isinstance(model.encoder, LatentEncoder):
        print(f"{script}: {path} has no global z", file=sys.stderr)
        sys.exit(2)
    return model
