"""Every file in assets/weights loads as the model its card names, within the size limit,
and the ablations are the models their cards describe (a spatial z with the truth path; a
global z read by place with a prior that sees where); the learned grasp policy's net
loads as its card says."""

import json

import pytest
from card_fields import assert_card_describes

from picksim.bench.learned_policy import SHIPPED as GRASP_NET
from picksim.bench.learned_policy import load_net
from picksim.bench.registry import WEIGHTS_DIR
from segmentation.checkpoint import load

LIMIT_BYTES = 25 * 10**6
SHIPPED = sorted(p for p in WEIGHTS_DIR.glob("*.pt") if p != GRASP_NET)


def test_the_expected_files_are_shipped():
    assert {p.stem for p in SHIPPED} >= {"maskrcnn", "latent", "latent_shared", "latent_spatial",
                                         "latent_placed"}
    assert GRASP_NET.is_file()


def test_the_grasp_policy_net_loads_as_its_card_says():
    card = json.loads(GRASP_NET.with_suffix(".json").read_text())
    assert GRASP_NET.stat().st_size <= LIMIT_BYTES and card["bytes"] == GRASP_NET.stat().st_size
    assert card["file"] == f"assets/weights/{GRASP_NET.name}" and card["kind"] == "grasp_fcn"
    net = load_net(GRASP_NET)
    assert {"yaws": net.yaws, "cups": net.cups, "width": net.width} == card["model_config"]


@pytest.mark.parametrize("weights", SHIPPED, ids=lambda p: p.stem)
def test_a_shipped_file_loads_as_its_card_says(weights):
    card = json.loads(weights.with_suffix(".json").read_text())
    assert weights.stat().st_size <= LIMIT_BYTES
    assert card["file"] == f"assets/weights/{weights.name}"
    assert card["bytes"] == weights.stat().st_size
    _, config, _ = load(weights, card["kind"])
    loaded = json.loads(json.dumps(vars(config)))  # tuples as the card's lists
    assert_card_describes(card["model_config"], loaded, getattr(config, "form", None))


def test_the_spatial_ablation_carries_the_truth_path():
    _, config, _ = load(WEIGHTS_DIR / "latent_spatial.pt", "latent")
    assert config.form == "spatial" and config.encoder_truth_gain == 3.0


def test_the_placed_ablation_reads_one_global_code_by_place():
    _, config, _ = load(WEIGHTS_DIR / "latent_placed.pt", "latent")
    assert config.form == "placed" and config.injection == "placed"
    assert config.prior == "placed" and config.encoder_truth_statistic == "grid"
