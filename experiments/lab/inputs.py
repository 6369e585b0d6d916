"""The data set an experiment reads: opened, or a UsageError naming what to make first
(the script ends it as one line and exit 2, `picksim.errors.run_script`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from picksim.errors import UsageError

if TYPE_CHECKING:
    from segmentation.data import ToteDataset

# The protocol's SimApparel-5K (the paper's split sizes plus a test split of its own), where
# README's command writes it; experiment scripts read it unless given --data.
DATA_SET = "data/a23"
GENERATE_DATA_SET = ("picksim generate --scenes 5124 --split train=4198,val=463,test=463 "
                     f"--out {DATA_SET} --workers 2")


def open_data_set(path: str, split: str) -> ToteDataset:
    """A split of a data set, or a UsageError naming what to make first: what every
    experiment script says when its data set is missing or malformed."""
    from segmentation.data import DataError, ToteDataset  # torch: only for scripts that read data

    try:
        return ToteDataset(path, split)
    except DataError as exc:
        raise UsageError(f"{exc}; make the data set first: `{GENERATE_DATA_SET}`") from None
