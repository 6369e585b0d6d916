"""The spatial-z ablation: a code per cell of the stride-16 level, chosen seam by seam."""

import dataclasses

import pytest
import torch
from tiny import TINY_LATENT, posteriors_with_a_truth_path, tiny_as, tiny_batch

from segmentation.checkpoint import load, save
from segmentation.latent_build import build_latent
from segmentation.latent_cells import SPATIAL_LEVEL
from segmentation.latent_spatial import SpatialConfig
from segmentation.latent_truth import meeting_map

SPATIAL = tiny_as(SpatialConfig)


def spatial_model(seed=0):
    torch.manual_seed(seed)
    return build_latent(SPATIAL)


def two_bags_and_one_pack():
    """Two bags 2 px apart, and one instance with a 2 px slit across it (a joined pack)."""
    bags = torch.zeros(2, 32, 64, dtype=torch.uint8)
    bags[0, 4:28, 2:20] = 1
    bags[1, 4:28, 22:40] = 1
    pack = torch.zeros(1, 32, 64, dtype=torch.uint8)
    pack[0, 4:28, 2:20] = 1
    pack[0, 4:28, 22:40] = 1
    return bags, pack


def test_meeting_map_marks_a_gap_between_items_and_not_a_seal_inside_one():
    bags, pack = two_bags_and_one_pack()
    gap, seal = meeting_map(bags, (32, 64)), meeting_map(pack, (32, 64))
    assert torch.equal(gap[0], seal[0])  # the same cover: the same look
    assert gap[1, 4:28, 19:23].all() and not gap[1, :, :16].any() and not gap[1, :, 26:].any()
    assert not seal[1].any()


def test_meeting_map_pads_to_the_canvas_and_takes_an_empty_tote():
    bags, _ = two_bags_and_one_pack()
    out = meeting_map(bags, (48, 80))
    assert out.shape == (2, 48, 80) and not out[:, 32:].any() and not out[:, :, 64:].any()
    assert not meeting_map(torch.zeros(0, 32, 64, dtype=torch.uint8), (32, 64)).any()


def test_spatial_model_trains_with_a_kl_summed_over_cells():
    model = spatial_model()
    images, targets = tiny_batch(2)
    out = model(images, targets)
    assert out["kl_per_dim"].shape == (SPATIAL.latent_dim,)
    assert torch.allclose(out["kl_per_dim"].sum(), out["kl"].detach(), rtol=1e-5)
    loss = sum(v for k, v in out.items() if k.startswith("loss_")) + out["kl"]
    loss.backward()
    for part in (model.encoder, model.prior, model.injection):
        assert sum(float(p.grad.abs().sum()) for p in part.parameters() if p.grad is not None) > 0


def test_the_posterior_reads_the_meeting_map():
    """The same image with its bags as two items or as one pack: different posteriors."""
    model = spatial_model()
    images, targets = tiny_batch(1)
    masks = targets[0]["masks"]
    joined = {**targets[0], "masks": masks.amax(dim=0, keepdim=True).expand_as(masks)}
    batch, (separate,) = model.transform(images, [targets[0]])
    features = model.backbone(batch.tensors)
    mu_a, _ = model.encoder(features, [separate], batch.image_sizes)
    mu_b, _ = model.encoder(features, [joined], batch.image_sizes)
    assert mu_a.shape[-2:] == features[SPATIAL_LEVEL].shape[-2:]
    assert not torch.allclose(mu_a, mu_b)


def test_a_change_of_one_cell_moves_the_maps_only_near_it():
    model = spatial_model().eval()
    images, _ = tiny_batch(1)
    with torch.no_grad():
        features = model.backbone(model.transform(images)[0].tensors)
        rows, cols = features[SPATIAL_LEVEL].shape[-2:]
        z = torch.zeros(2, SPATIAL.latent_dim, rows, cols)
        z[1, :, 0, 0] = 3.0
        a, b = (model.injection(features, z[i:i + 1])[SPATIAL_LEVEL] for i in range(2))
    change = (a - b).abs().amax(dim=(0, 1))
    assert change[0, 0] > 1e-3
    assert float(change[3:].abs().max()) == 0 and float(change[:, 3:].abs().max()) == 0


def test_spatial_samples_are_maps_and_reproducible():
    model = spatial_model().eval()
    images, _ = tiny_batch(1)
    a = model.sample(images, 3, torch.Generator().manual_seed(4))[0]
    b = model.sample(images, 3, torch.Generator().manual_seed(4))[0]
    assert len(a) == 3
    assert all(torch.equal(x["scores"], y["scores"]) for x, y in zip(a, b, strict=True))


def test_spatial_checkpoint_round_trip(tmp_path):
    model = spatial_model().eval()
    save(tmp_path / "s.pt", "latent", SPATIAL, model, half=True)
    loaded, config, _ = load(tmp_path / "s.pt", "latent")
    assert config == SPATIAL and type(loaded.prior) is type(model.prior)


def test_a_spatial_bias_and_a_spatial_field_in_the_papers_config_are_refused():
    with pytest.raises(TypeError, match="layout"):
        dataclasses.replace(TINY_LATENT, layout="spatial")  # the paper's z is global
    with pytest.raises(ValueError, match="needs the convs injection"):
        build_latent(dataclasses.replace(SPATIAL, injection="bias"))
    with pytest.raises(ValueError, match="must be >= 0"):
        build_latent(dataclasses.replace(SPATIAL, encoder_truth_gain=-1.0))


def test_a_truth_path_starts_the_posterior_carrying_the_meeting_map():
    """With `encoder_truth_gain` g, dimension 0 of the posterior mean starts as the learned
    encoder's plus g x the cell's share of meeting line; the other dimensions as without."""
    gain = 3.0
    carried, images, targets, features, (mu_plain, logvar_plain), (mu, logvar) = (
        posteriors_with_a_truth_path(SPATIAL, gain))
    level = features[SPATIAL_LEVEL]
    padded = (level.shape[-2] * 16, level.shape[-1] * 16)
    share = torch.nn.functional.avg_pool2d(meeting_map(targets[0]["masks"], padded)[None], 16)
    assert share[0, 1].max() > 0  # the tiny scene's two bags meet somewhere
    assert torch.allclose(mu[:, 0], mu_plain[:, 0] + gain * share[:, 1], atol=1e-5)
    assert torch.allclose(mu[:, 1:], mu_plain[:, 1:]) and torch.equal(logvar, logvar_plain)
    carried.posterior_share = 1.0  # decode from the posterior: the losses reach the path
    out = carried(images, [dict(t) for t in tiny_batch(1)[1]])
    sum(v for k, v in out.items() if k.startswith("loss_")).backward()
    assert carried.encoder.truth.weight.grad.abs().sum() > 0  # the path trains
