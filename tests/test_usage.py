"""posterior_usage: the own-vs-other posterior loss gap that says whether the decoder uses z."""


import pytest
import torch
from tiny import TINY_LATENT, TinyScenes, tiny_as

from segmentation.latent_build import build_latent
from segmentation.latent_spatial import SpatialConfig
from segmentation.usage import posterior_usage


def model_for(layout):
    torch.manual_seed(0)
    return build_latent(TINY_LATENT if layout == "global" else tiny_as(SpatialConfig))


@pytest.mark.parametrize("layout", ["global", "spatial"])
def test_a_decoder_blind_to_z_shows_no_gap(layout):
    model = model_for(layout)
    model.injection.zero_z()
    usage = posterior_usage(model, TinyScenes(3), images=3)
    assert usage["images"] == 3
    assert usage["loss_own_posterior"] == usage["loss_other_posterior"] == usage["loss_prior_mean"]
    assert usage["own_minus_other"] == 0 and usage["own_better_share"] == 0


def test_a_decoder_that_reads_z_moves_its_losses_and_the_mode_is_kept():
    model = model_for("global")
    with torch.no_grad():
        model.injection.first.weight[:, -model.latent_dim:] *= 50  # z dominates the maps
    model.eval()
    usage = posterior_usage(model, TinyScenes(3), images=3)
    assert not model.training
    assert usage["loss_own_posterior"] != usage["loss_other_posterior"]
    assert usage["posterior_mean_distance_in_prior_sigmas"] > 0


def test_one_image_is_its_own_other():
    usage = posterior_usage(model_for("global"), TinyScenes(1), images=5)
    assert usage["images"] == 1 and usage["own_minus_other"] == 0
