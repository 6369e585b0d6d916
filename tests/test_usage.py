"""posterior_usage: the own-vs-other posterior loss gap that says whether the decoder uses z."""

import dataclasses
import math

import pytest
import torch
from tiny import TINY_LATENT, TinyScenes

from segmentation.latent_build import build_latent
from segmentation.usage import (
    best_code,
    code_loss,
    encode,
    injection_balance,
    kind_code_response,
    posterior_usage,
    prior_fit,
)


def model_for(layout):
    torch.manual_seed(0)
    return build_latent(dataclasses.replace(TINY_LATENT, layout=layout))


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


def touching_scene(gap: int):
    """Two bags side by side, `gap` px apart (0: flush, a seam at column 40, mid-cell)."""
    image = torch.zeros(4, 64, 96)
    masks = torch.zeros(2, 64, 96, dtype=torch.uint8)
    masks[0, 8:56, 8:40] = 1
    masks[1, 8:56, 40 + gap:88] = 1
    image[:3] = masks[0] * 0.4 + masks[1] * 0.8
    boxes = torch.tensor([[8, 8, 40, 56], [40 + gap, 8, 88, 56]], dtype=torch.float32)
    return image, {"boxes": boxes, "labels": torch.ones(2, dtype=torch.int64), "masks": masks}


class Fixed:
    def __init__(self, *scenes):
        self.scenes = scenes

    def __len__(self):
        return len(self.scenes)

    def load(self, index):
        return self.scenes[index]


def test_a_prior_equal_to_the_posterior_fits_it_exactly(monkeypatch):
    model = model_for("spatial")
    monkeypatch.setattr(model.encoder, "forward", lambda features, targets, sizes:
                        model.prior(features))
    fit = prior_fit(model, Fixed(touching_scene(0), touching_scene(20)), images=2)
    assert fit["images"] == 2 and fit["seam_cells"] > 0
    for d in fit["dims"]:
        assert d["error_seam"] == d["error_elsewhere"] == 0
        assert d["prior_mean_r2"] is None or d["prior_mean_r2"] == pytest.approx(1.0)


def test_the_prior_s_sigma_and_error_are_split_at_seam_cells(monkeypatch):
    model = model_for("spatial")
    mu_q = torch.tensor([[1.0, 3.0]]).repeat(4, 3)[None, None].repeat(1, 8, 1, 1)  # 4 x 6

    def prior(features):
        rows, cols = features["2"].shape[-2:]
        return torch.zeros(1, 8, rows, cols), torch.full((1, 8, rows, cols), 2 * math.log(2))

    monkeypatch.setattr(model.prior, "forward", prior)
    monkeypatch.setattr(model.encoder, "forward", lambda f, t, s: (mu_q, torch.zeros_like(mu_q)))
    fit = prior_fit(model, Fixed(touching_scene(0)), images=1)
    assert fit["cells"] == 24 and 0 < fit["seam_cells"] < 24
    d = fit["dims"][3]
    # Posterior means 1 and 3 in equal numbers: variance 1, mean square 5 -> R^2 = 1 - 5.
    assert d["posterior_mean_sd"] == pytest.approx(1.0)
    assert d["prior_mean_r2"] == pytest.approx(-4.0)
    assert d["prior_sigma_seam"] == d["prior_sigma_elsewhere"] == pytest.approx(2.0)
    assert d["posterior_sigma"] == pytest.approx(1.0)
    seam_far = prior_fit(model, Fixed(touching_scene(30)), images=1)
    assert seam_far["seam_cells"] == 0
    assert seam_far["dims"][0]["prior_sigma_seam"] is None


def test_prior_fit_needs_a_spatial_z():
    with pytest.raises(ValueError, match="spatial"):
        prior_fit(model_for("global"), Fixed(touching_scene(0)), images=1)


def test_a_decoder_blind_to_z_answers_both_kinds_codes_alike():
    model = model_for("global")
    model.injection.zero_z()
    model.train()
    scene = encode(model, TinyScenes(1), 0)
    codes = {False: torch.zeros(TINY_LATENT.latent_dim), True: torch.full(
        (TINY_LATENT.latent_dim,), 3.0)}
    gap, singles, packs = kind_code_response(model, scene, codes, True, seed=0)
    assert gap == 0 and singles == packs
    assert model.training


def test_a_decoder_that_reads_z_answers_two_codes_differently():
    model = model_for("global")
    model.train()
    scene = encode(model, TinyScenes(1), 0)
    codes = {False: torch.full((TINY_LATENT.latent_dim,), -3.0),
             True: torch.full((TINY_LATENT.latent_dim,), 3.0)}
    assert kind_code_response(model, scene, codes, True, seed=0)[0] != 0


def test_the_best_code_lowers_the_loss_on_the_deciding_boxes_and_leaves_the_decoder_alone():
    model = model_for("global")
    with torch.no_grad():
        model.injection.first.weight[:, -model.latent_dim:] *= 20  # z moves the maps
    model.train()
    with torch.no_grad():
        scene = encode(model, TinyScenes(1), 0)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    boxes = scene.targets[0]["boxes"] + torch.tensor([2.0, -2.0, 4.0, 1.0])
    found, curve = best_code(model, scene, scene.mu_p, boxes, steps=8, lr=0.1, seed=0)
    assert len(curve) == 9 and found.shape == scene.mu_p.shape
    assert curve[-1] < curve[0]
    assert not torch.equal(found, scene.mu_p)
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())
    with torch.no_grad():
        again = float(code_loss(model, scene, found, boxes, seed=0))
    assert again == pytest.approx(curve[-1])  # the same RoIs every time: a function of z


def test_a_decoder_blind_to_z_gives_every_code_the_same_loss():
    model = model_for("spatial")
    model.injection.zero_z()
    model.train()
    with torch.no_grad():
        scene = encode(model, TinyScenes(1), 0)
        boxes = scene.targets[0]["boxes"]
        losses = [float(code_loss(model, scene, z, boxes, seed=4))
                  for z in (scene.mu_p, scene.mu_q, 3 * torch.randn_like(scene.mu_p))]
    assert losses[0] == losses[1] == losses[2]


def test_injection_balance_sees_a_code_that_sets_the_units_or_none():
    torch.manual_seed(0)
    model = build_latent(dataclasses.replace(TINY_LATENT, injection="placed", place_channels=2))
    features = {"0": torch.randn(1, TINY_LATENT.fpn_channels, 16, 24)}
    z = torch.randn(1, TINY_LATENT.latent_dim)
    injection = model.injection
    injection.zero_z()
    blind = injection_balance(injection, features, z)["0"]
    assert blind["tiled_std"] == blind["placed_std"] == blind["code_switches"] == 0
    assert blind["image_std"] > 0 and 0 < blind["units_on"] < 1
    with torch.no_grad():
        injection.first.weight[:, -TINY_LATENT.latent_dim:] = 100.0  # the tiled z drowns all
    loud = injection_balance(injection, features, z)["0"]
    assert loud["tiled_std"] > 10 * loud["image_std"] and loud["code_switches"] > 0.2
    plain = build_latent(TINY_LATENT).injection  # the paper's: no placed part
    assert set(injection_balance(plain, features, z)["0"]) == {
        "image_std", "tiled_std", "units_on", "code_switches"}
