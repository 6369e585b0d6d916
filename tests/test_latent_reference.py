"""The reference form's parts: a 1 x 1 conv per level, the attention encoder, the prior per
level, and how they are built, saved and named."""

import dataclasses
from collections import OrderedDict

import pytest
import torch
import torch.nn.functional as F
from hypothesis import given, settings
from hypothesis import strategies as st
from tiny import TINY_LATENT, tiny_batch

from segmentation.checkpoint import load, save
from segmentation.latent_build import build_latent, check_config, form_of
from segmentation.latent_reference import (
    AttentionEncoder,
    LevelInjection,
    LevelPrior,
    box_coordinates,
)
from segmentation.latent_truth import TruthConfig

REFERENCE = dataclasses.replace(TINY_LATENT, injection="levels", prior="levels",
                                encoder="attention", encoder_roi=16, encoder_node=32,
                                attention_layers=2)
LEVELS = 4


def maps(seed=0, channels=64, batch=2):
    g = torch.Generator().manual_seed(seed)
    return OrderedDict((str(i), torch.randn(batch, channels, 16 >> i, 24 >> i, generator=g))
                       for i in range(LEVELS))


def test_each_level_has_its_own_conv_over_features_and_tiled_z():
    """The shift form equals the literal conv over [f, tiled z], level by level, with
    each level's own weights."""
    torch.manual_seed(0)
    injection = LevelInjection(64, LEVELS, REFERENCE)
    assert len(injection.convs) == LEVELS
    assert not torch.equal(injection.convs[0].weight, injection.convs[1].weight)
    features, z = maps(), torch.randn(2, REFERENCE.latent_dim)
    out = injection(features, z)
    for conv, (name, f) in zip(injection.convs, features.items(), strict=True):
        tiled = z[:, :, None, None].expand(-1, -1, *f.shape[-2:])
        literal = F.conv2d(torch.cat([f, tiled], dim=1), conv.weight, conv.bias)
        assert torch.allclose(out[name], literal, atol=1e-5)


def test_the_default_start_mixes_the_features_and_the_identity_start_keeps_them():
    torch.manual_seed(0)
    features, zero = maps(), torch.zeros(2, REFERENCE.latent_dim)
    mixed = LevelInjection(64, LEVELS, REFERENCE)(features, zero)
    assert all((mixed[n] - f).abs().mean() > 0.1 for n, f in features.items())
    kept = LevelInjection(64, LEVELS, dataclasses.replace(REFERENCE, injection_start="identity"))
    assert all(torch.allclose(kept(features, zero)[n], f, atol=1e-6)
               for n, f in features.items())
    # z's weights keep torch's default scale: uniform within 1 / sqrt(fan in)
    z_weights = kept.convs[0].weight[:, 64:]
    bound = 1 / (64 + REFERENCE.latent_dim) ** 0.5
    assert z_weights.abs().max() <= bound and z_weights.std() > 0.4 * bound


def test_zero_z_makes_the_maps_independent_of_z():
    injection = LevelInjection(64, LEVELS, REFERENCE)
    injection.zero_z()
    features = maps()
    a = injection(features, torch.randn(2, REFERENCE.latent_dim))
    b = injection(features, torch.randn(2, REFERENCE.latent_dim))
    assert all(torch.equal(a[n], b[n]) for n in a)


def test_an_unknown_start_is_refused():
    with pytest.raises(ValueError, match="injection_start"):
        LevelInjection(64, LEVELS, dataclasses.replace(REFERENCE, injection_start="quiet"))


def test_box_coordinates_run_from_corner_to_corner():
    grid = box_coordinates(3, 5, torch.zeros(1))
    assert grid.shape == (3, 2, 5, 5)
    assert grid[0, 0, 0, 0] == -1 and grid[0, 0, 0, -1] == 1  # x across
    assert grid[0, 1, 0, 0] == -1 and grid[0, 1, -1, 0] == 1  # y down


def encoder_inputs(seed=0):
    images, targets = tiny_batch(2, seed=seed)
    features = maps(seed, batch=2)
    return features, targets, [(64, 96)] * 2


def test_the_encoder_gives_one_gaussian_per_image_and_the_bias_for_an_empty_tote():
    torch.manual_seed(0)
    encoder = AttentionEncoder(64, REFERENCE)
    features, targets, sizes = encoder_inputs()
    mu, logvar = encoder(features, targets, sizes)
    assert mu.shape == logvar.shape == (2, REFERENCE.latent_dim)
    empty = [{"boxes": torch.zeros(0, 4), "masks": torch.zeros(0, 64, 96, dtype=torch.uint8),
              "labels": torch.zeros(0, dtype=torch.int64)}, targets[1]]
    mu_e, _ = encoder(features, empty, sizes)
    assert torch.allclose(mu_e[0], encoder.head.bias[:REFERENCE.latent_dim])
    assert torch.allclose(mu_e[1], mu[1], atol=1e-5)  # images are encoded apart


@settings(max_examples=10, deadline=None)
@given(st.permutations([0, 1]))
def test_the_encoder_does_not_depend_on_the_order_of_the_instances(order):
    torch.manual_seed(0)
    encoder = AttentionEncoder(64, REFERENCE)
    features, targets, sizes = encoder_inputs()
    shuffled = [{k: v[list(order)] for k, v in targets[0].items()}, targets[1]]
    assert torch.allclose(encoder(features, targets, sizes)[0],
                          encoder(features, shuffled, sizes)[0], atol=1e-5)


def test_the_encoder_reads_where_the_mask_lies_in_its_box():
    """The map is flattened, not averaged: the same mask pixels on the box's other side
    give another code."""
    torch.manual_seed(0)
    encoder = AttentionEncoder(64, REFERENCE)
    features, targets, sizes = encoder_inputs()
    box = torch.tensor([[10.0, 10.0, 60.0, 40.0]])
    left, right = (torch.zeros(1, 64, 96, dtype=torch.uint8) for _ in range(2))
    left[0, 10:40, 10:35], right[0, 10:40, 35:60] = 1, 1
    one = [{"boxes": box, "masks": m, "labels": torch.ones(1, dtype=torch.int64)}
           for m in (left, right)]
    a = encoder(OrderedDict((n, f[:1]) for n, f in features.items()), one[:1], sizes[:1])[0]
    b = encoder(OrderedDict((n, f[:1]) for n, f in features.items()), one[1:], sizes[:1])[0]
    assert (a - b).abs().max() > 1e-4


def test_a_crop_size_the_pools_cannot_divide_is_refused():
    with pytest.raises(ValueError, match="encoder_roi"):
        AttentionEncoder(64, dataclasses.replace(REFERENCE, encoder_roi=20))


def test_the_prior_sums_one_stack_per_level():
    torch.manual_seed(0)
    prior = LevelPrior(64, LEVELS, REFERENCE)
    features = maps()
    mu, logvar = prior(features)
    total = sum(s(f).mean(dim=(2, 3)) for s, f in zip(prior.stacks, features.values(),
                                                         strict=True))
    d = REFERENCE.latent_dim
    assert torch.allclose(mu, total[:, :d], atol=1e-5)
    assert torch.allclose(logvar, total[:, d:].clamp(-10, 6), atol=1e-5)
    with torch.no_grad():  # a level's own stack moves only that level's share
        prior.stacks[2][-1].bias[:d] += 1.0
    assert torch.allclose(prior(features)[0], mu + 1.0, atol=1e-5)


def test_the_reference_parts_come_together():
    check_config(REFERENCE)
    for part in ("injection", "prior", "encoder"):
        mixed = dataclasses.replace(REFERENCE, **{part: getattr(TINY_LATENT, part)})
        with pytest.raises(ValueError, match="come together"):
            check_config(mixed)
    with pytest.raises(ValueError, match="the truth path goes on the text's encoder"):
        check_config(TruthConfig(**dataclasses.asdict(REFERENCE)))


def test_the_reference_model_trains_samples_and_round_trips(tmp_path):
    torch.manual_seed(0)
    model = build_latent(REFERENCE)
    assert form_of(REFERENCE) == "reference"
    images, targets = tiny_batch(2)
    out = model(images, targets)
    loss = sum(v for k, v in out.items() if k.startswith("loss_")) + out["kl"]
    loss.backward()
    assert model.injection.convs[0].weight.grad.abs().sum() > 0
    assert model.encoder.head.weight.grad.abs().sum() > 0  # z reaches the losses
    model.eval()
    samples = model.sample(images[:1], 3, torch.Generator().manual_seed(0))
    assert len(samples) == 1 and len(samples[0]) == 3
    save(tmp_path / "m.pt", "latent", REFERENCE, model)
    again, config, _ = load(tmp_path / "m.pt", "latent")
    assert config == REFERENCE
    assert all(torch.equal(a, b) for a, b in zip(model.state_dict().values(),
                                                  again.state_dict().values(), strict=True))
