"""A data set's tote rebuilt from its seed gives each joined pack two compartments, and a
data set the scene code no longer makes is refused, not measured."""

import numpy as np
import pytest
from lab.compartments import CompartmentTruth

from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.sim.dataset import generate
from segmentation.data import ToteDataset
from segmentation.metrics import label_map


@pytest.fixture(scope="module")
def packed(tmp_path_factory) -> ToteDataset:
    out = tmp_path_factory.mktemp("packed")
    generate(out, 1, "val=1", seed=3, config=SceneConfig(bags_min=6, bags_max=8,
                                                         joined_pair_share=1.0),
             progress=False)
    return ToteDataset(out, "val")


def test_the_items_are_kept_and_each_pack_gets_a_second_compartment(packed):
    truths = packed.truth_masks(0).astype(bool)
    parts, item_of = CompartmentTruth(packed).labels(packed, 0, truths)
    items = label_map(truths)
    for label, item in item_of.items():  # every compartment lies inside its item
        assert np.all(items[parts == label] == item)
    assert set(item_of.values()) == {int(i) for i in np.unique(items) if i > 0}
    assert len(item_of) > len(truths)  # joined_pair_share 1: some pack was made


def test_a_data_set_the_scene_code_no_longer_rebuilds_is_a_usage_error(packed):
    truths = packed.truth_masks(0).astype(bool)[1:]  # an item gone: not the tote its seed makes
    with pytest.raises(UsageError, match="rebuilt from its seed differs"):
        CompartmentTruth(packed).labels(packed, 0, truths)
