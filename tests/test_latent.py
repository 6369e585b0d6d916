import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tiny import TINY, TINY_LATENT, posteriors_with_a_truth_path, tiny_as, tiny_batch

from segmentation.checkpoint import CheckpointError, load, save
from segmentation.latent import BiasInjection, LatentEncoder, LatentPrior, gaussian_kl
from segmentation.latent_build import build_latent
from segmentation.latent_placed import PlacedConfig, PlacedPrior
from segmentation.latent_spatial import SpatialConfig
from segmentation.latent_truth import TruthConfig, grid_truth
from segmentation.maskrcnn import build_maskrcnn
from segmentation.segmenter import LatentSegmenter
from segmentation.train import initialise


def latent_model(seed=0):
    torch.manual_seed(seed)
    return build_latent(TINY_LATENT)


def test_training_outputs_losses_and_kl():
    model = latent_model()
    images, targets = tiny_batch(2)
    targets[1] = {"boxes": torch.zeros(0, 4), "labels": torch.zeros(0, dtype=torch.int64),
                  "masks": torch.zeros(0, 64, 96, dtype=torch.uint8)}  # an empty tote
    out = model(images, targets)
    assert {"loss_classifier", "loss_mask", "loss_objectness", "kl", "kl_per_dim"} <= set(out)
    assert out["kl"].ndim == 0 and out["kl"] > 0
    assert out["kl_per_dim"].shape == (TINY_LATENT.latent_dim,)
    assert torch.allclose(out["kl_per_dim"].sum(), out["kl"].detach())


def test_eval_and_samples_follow_torchvisions_convention():
    model = latent_model().eval()
    model.roi_heads.score_thresh = 0.0  # an untrained model's scores: keep its detections
    images, _ = tiny_batch(2)
    with torch.no_grad():
        mean = model(images)
    samples = model.sample(images, 3, torch.Generator().manual_seed(0))
    assert len(mean) == 2 and len(samples) == 2 and all(len(s) == 3 for s in samples)
    for det in [*mean, *samples[0], *samples[1]]:
        n = len(det["scores"])
        assert n > 0  # shapes of an empty output would say nothing
        assert det["boxes"].shape == (n, 4) and det["masks"].shape == (n, 1, 64, 96)
        assert det["masks"].dtype == torch.float32 and det["labels"].dtype == torch.int64
    again = model.sample(images, 3, torch.Generator().manual_seed(0))
    assert torch.equal(again[1][2]["scores"], samples[1][2]["scores"])
    with pytest.raises(ValueError, match="k must be at least 1"):
        model.sample(images, 0)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=4, max_size=4))
def test_analytic_kl_equals_torch_distributions(values):
    mu_q, lv_q, mu_p, lv_p = (torch.tensor([v]) for v in values)
    ours = gaussian_kl(mu_q, lv_q, mu_p, lv_p)
    q = torch.distributions.Normal(mu_q, (0.5 * lv_q).exp())
    p = torch.distributions.Normal(mu_p, (0.5 * lv_p).exp())
    assert torch.allclose(ours, torch.distributions.kl_divergence(q, p), rtol=1e-4, atol=1e-5)


def test_gradient_reaches_encoder_prior_and_injection():
    model = latent_model()
    images, targets = tiny_batch(2)
    out = model(images, targets)
    loss = sum(v for k, v in out.items() if k.startswith("loss_")) + out["kl"]
    loss.backward()
    for part in (model.encoder, model.prior, model.injection):
        grads = [p.grad for p in part.parameters()]
        assert all(g is not None for g in grads)
        assert sum(float(g.abs().sum()) for g in grads) > 0


def test_the_balanced_kl_term_trains_the_prior_and_not_the_encoder():
    model = latent_model()
    images, targets = tiny_batch(2)
    out = model(images, targets)
    assert torch.allclose(out["kl_prior"], out["kl"])  # the same value, other gradients
    out["kl_prior"].backward()
    assert all(p.grad is None or not p.grad.any() for p in model.encoder.parameters())
    assert sum(float(p.grad.abs().sum()) for p in model.prior.parameters()) > 0


def test_the_prior_stage_loss_is_the_kl_and_trains_the_prior_alone():
    model = latent_model()
    images, targets = tiny_batch(2)
    torch.manual_seed(0)
    joint = model(images, targets)["kl"]
    out = model.prior_fit_loss(images, targets)
    assert torch.allclose(out["kl_prior"], joint)
    out["kl_prior"].backward()
    for part in (model.backbone, model.encoder, model.injection, model.rpn, model.roi_heads):
        assert all(p.grad is None for p in part.parameters())
    assert sum(float(p.grad.abs().sum()) for p in model.prior.parameters()) > 0


def test_fitted_alone_the_prior_closes_most_of_its_kl():
    # The posteriors are fixed (nothing else trains), so the KL has an optimum the prior
    # can reach: a prior that stays near where it started cannot pass this.
    model = latent_model()
    images, targets = tiny_batch(2)
    optimiser = torch.optim.Adam(model.prior.parameters(), lr=1e-2)
    first = float(model.prior_fit_loss(images, targets)["kl"])
    for _ in range(80):
        optimiser.zero_grad()
        loss = model.prior_fit_loss(images, targets)["kl_prior"]
        loss.backward()
        optimiser.step()
    assert float(loss.detach()) < 0.3 * first


def test_a_maskrcnn_checkpoint_starts_the_shared_injections_decoder_unchanged(tmp_path):
    torch.manual_seed(1)
    baseline = build_maskrcnn(TINY).eval()
    save(tmp_path / "m.pt", "maskrcnn", TINY, baseline)
    model = build_latent(dataclasses.replace(TINY_LATENT, injection="bias"))
    counts = initialise(model, tmp_path / "m.pt")
    assert counts["ignored"] == 0 and counts["left_new"] > 0
    model.injection.zero_z()  # z switched off
    model.eval()
    images, _ = tiny_batch(1)
    with torch.no_grad():
        a, b = baseline(images)[0], model(images)[0]
    assert torch.allclose(a["scores"], b["scores"], atol=1e-5)


def overfit(model, steps, kl_weight=0.0):
    images, targets = tiny_batch(4)
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(steps):
        out = model(images, targets)
        loss = sum(v for k, v in out.items() if k.startswith("loss_")) + kl_weight * out["kl"]
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(float(loss.detach()))
    return losses


@pytest.mark.slow
def test_a_short_overfit_lowers_the_loss_and_the_latent_is_used():
    model = latent_model()
    model.injection.zero_z()  # start with z ignored: any use of z below was learned
    losses = overfit(model, 50)
    assert np.mean(losses[-5:]) < 0.6 * np.mean(losses[:5])
    model.eval()
    images, _ = tiny_batch(1)
    with torch.no_grad():
        features = model.backbone(model.transform(images)[0].tensors)
        z = torch.zeros(2, TINY_LATENT.latent_dim)
        z[1] = 3.0
        a, b = (model.injection(features, z[i:i + 1]) for i in range(2))
    change = max(float((a[n] - b[n]).abs().mean() / a[n].abs().mean()) for n in a)
    assert change > 0.01  # outputs move with z


def test_latent_checkpoint_round_trip(tmp_path):
    model = latent_model().eval()
    save(tmp_path / "l.pt", "latent", TINY_LATENT, model, half=True)
    loaded, config, meta = load(tmp_path / "l.pt", "latent")
    assert config == TINY_LATENT and meta["stored_as"] == "fp16"
    weight = model.prior.mlp[0].weight
    assert torch.allclose(loaded.prior.mlp[0].weight, weight, atol=1e-3)
    assert loaded.prior.mlp[0].weight.dtype == torch.float32
    with pytest.raises(CheckpointError, match="holds a latent model, not maskrcnn"):
        load(tmp_path / "l.pt", "maskrcnn")


@pytest.mark.parametrize("mode", ["mean", "confidence", "union"])
def test_latent_segmenter_is_deterministic_per_observation(mode, monkeypatch):
    monkeypatch.setattr("segmentation.inference.MIN_SCORE", 0.0)  # an untrained model's scores
    segmenter = LatentSegmenter(latent_model(), mode=mode, p=0.5, samples=3)
    rng = np.random.default_rng(0)
    obs = SimpleNamespace(color=rng.integers(0, 255, (64, 96, 3), dtype=np.uint8),
                          height=rng.uniform(0, 0.1, (64, 96)).astype(np.float32))
    a, b = segmenter.predict(obs), segmenter.predict(obs)
    assert a.masks.shape[1:] == (64, 96) and a.masks.dtype == bool
    assert np.array_equal(a.masks, b.masks) and np.array_equal(a.scores, b.scores)
    assert len(a.samples) == (0 if mode == "mean" else 3)


def test_latent_segmenter_rejects_bad_settings():
    with pytest.raises(ValueError, match="p must lie in"):
        LatentSegmenter(latent_model(), p=1.5)
    with pytest.raises(ValueError, match="unknown mode"):
        LatentSegmenter(latent_model(), mode="vote")


@pytest.mark.slow
def test_picksim_run_takes_a_latent_checkpoint(tmp_path):
    import json
    import subprocess
    import sys

    from segmentation.latent import LatentConfig
    torch.manual_seed(0)
    reference = LatentConfig(injection="levels", prior="levels", encoder="attention")  # latent's
    save(tmp_path / "l.pt", "latent", reference, build_latent(reference), half=True)
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "run", "--model", "latent",
                             "--p", "0.9", "--samples", "4", "--weights", str(tmp_path / "l.pt"),
                             "--grasps", "2", "--workers", "1", "--out", str(tmp_path / "run")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["model"] == "latent confidence p=0.9 K=4 (l.pt)" and summary["attempts"] >= 2


def test_temperature_zero_samples_are_the_prior_mean_and_negative_is_refused():
    model = latent_model().eval()
    images, _ = tiny_batch(1)
    with torch.no_grad():
        mean = model(images)[0]
    for found in model.sample(images, 2, torch.Generator().manual_seed(0), temperature=0.0)[0]:
        assert torch.allclose(found["scores"], mean["scores"], atol=1e-5)
        assert torch.allclose(found["boxes"], mean["boxes"], atol=1e-3)
    with pytest.raises(ValueError, match="temperature"):
        model.sample(images, 2, temperature=-1.0)


def injection_shares(model):
    """How far the injection moves the FPN maps (share of their spread): at z = 0 against
    the bare maps, and for a unit change of one z dimension."""
    images, _ = tiny_batch(1)
    with torch.no_grad():
        features = model.backbone(model.transform(images)[0].tensors)
        z = torch.zeros(2, model.latent_dim)
        z[1, 0] = 1.0
        a, b = (model.injection(features, z[i:i + 1]) for i in range(2))
    spread = {n: float(f.std()) for n, f in features.items()}
    moved = max(float((a[n] - features[n]).std()) / spread[n] for n in a)
    by_z = min(float((a[n] - b[n]).std()) / spread[n] for n in a)
    return moved, by_z


def test_the_papers_injection_lets_a_unit_of_z_move_the_maps_measurably():
    moved, by_z = injection_shares(latent_model())
    assert moved < 0.3 and by_z > 0.03
    bias = build_latent(dataclasses.replace(TINY_LATENT, injection="bias"))
    moved, by_z = injection_shares(bias)
    assert moved < 1e-6 and by_z < 0.03  # the ablation starts as the identity, z barely seen


def test_the_papers_injection_acts_differently_at_every_pixel():
    """The bias ablation shifts every pixel of a channel by the same amount; the convs
    do not: the change z makes varies across the map."""
    images, _ = tiny_batch(1)
    for injection, varies in (("convs", True), ("bias", False)):
        torch.manual_seed(0)
        model = build_latent(dataclasses.replace(TINY_LATENT, injection=injection)).eval()
        with torch.no_grad():
            features = model.backbone(model.transform(images)[0].tensors)
            z = torch.randn(2, model.latent_dim)
            a, b = (model.injection(features, z[i:i + 1])["0"] for i in range(2))
        spread_over_pixels = float((a - b).flatten(2).std(dim=2).mean())
        assert (spread_over_pixels > 1e-3) == varies


def test_a_checkpoint_from_before_the_injection_field_loads_as_the_bias_ablation(tmp_path):
    config = dataclasses.replace(TINY_LATENT, injection="bias")
    save(tmp_path / "old.pt", "latent", config, build_latent(config))
    payload = torch.load(tmp_path / "old.pt", weights_only=True)
    del payload["config"]["injection"]
    torch.save(payload, tmp_path / "old.pt")
    model, loaded, _ = load(tmp_path / "old.pt", "latent")
    assert loaded.injection == "bias" and isinstance(model.injection, BiasInjection)


def test_image_truth_counts_meetings_per_bag_pixel():
    """Two 10 x 10 bags 2 px apart meet (within 3 px) along a band; joined into one
    instance they do not: the pack's seal is no meeting."""
    from segmentation.latent_truth import image_truth

    masks = torch.zeros(2, 20, 40, dtype=torch.uint8)
    masks[0, 5:15, 5:15] = 1
    masks[1, 5:15, 17:27] = 1
    separate, = image_truth([{"masks": masks}])
    assert separate[0] == pytest.approx(200 / 800)
    assert 0 < separate[1] < 0.5
    joined, = image_truth([{"masks": masks.amax(dim=0, keepdim=True)}])
    assert joined[0] == separate[0] and joined[1] == 0
    empty, = image_truth([{"masks": torch.zeros(0, 20, 40, dtype=torch.uint8)}])
    assert torch.equal(empty, torch.zeros(2))


def test_a_global_truth_path_adds_gain_times_the_meeting_share():
    from segmentation.latent_truth import image_truth

    gain = 10.0
    _, _, targets, _, (mu_plain, logvar_plain), (mu, logvar) = posteriors_with_a_truth_path(
        tiny_as(TruthConfig), gain, n=2)
    share = image_truth(targets)[:, 1]
    assert (share > 0).all()  # the tiny scenes' bags meet
    assert torch.allclose(mu[:, 0], mu_plain[:, 0] + gain * share, atol=1e-5)
    assert torch.allclose(mu[:, 1:], mu_plain[:, 1:]) and torch.equal(logvar, logvar_plain)


def test_the_area_statistic_is_zero_at_the_midpoint_and_doubles_to_tanh_2():
    from segmentation.latent_truth import AREA_MIDPOINT_SHARE, image_truth

    def tote(share, n):
        masks = torch.zeros(n, 100, 100, dtype=torch.uint8)
        for k in range(n):
            masks[k].view(-1)[k * 3000:k * 3000 + round(share * 10000)] = 1
        return {"masks": masks}

    mid, double = image_truth([tote(AREA_MIDPOINT_SHARE, 2), tote(2 * AREA_MIDPOINT_SHARE, 1)],
                              "area")[:, 1]
    assert mid == pytest.approx(0.0, abs=2e-3)
    assert double == pytest.approx(math.tanh(2.0), rel=1e-3)
    empty = image_truth([{"masks": torch.zeros(0, 20, 40, dtype=torch.uint8)}], "area")
    assert torch.equal(empty, torch.zeros(1, 2))


def test_a_global_truth_path_can_start_from_the_area_statistic():
    from segmentation.latent_truth import image_truth

    config = tiny_as(TruthConfig, encoder_truth_statistic="area")
    _, _, targets, _, (mu_plain, _), (mu, _) = posteriors_with_a_truth_path(config, 3.0, n=2)
    area = image_truth(targets, "area")[:, 1]
    assert torch.allclose(mu[:, 0], mu_plain[:, 0] + 3.0 * area, atol=1e-5)
    assert not torch.allclose(area, image_truth(targets)[:, 1])


def test_the_area_statistic_is_refused_for_a_spatial_z_or_a_bad_name():
    for form, statistic in ((SpatialConfig, "area"), (TruthConfig, "volume")):
        with pytest.raises(ValueError, match="statistic"):
            build_latent(tiny_as(form, encoder_truth_statistic=statistic))


def test_the_grid_truth_marks_the_cell_where_two_bags_meet():
    from segmentation.latent_cells import GRID_STRIDE, SPATIAL_STRIDE, grid_cells
    from segmentation.latent_truth import grid_truth

    masks = torch.zeros(2, 64, 96, dtype=torch.uint8)
    masks[0, 0:20, 0:40] = 1
    masks[1, 0:20, 41:80] = 1  # they meet on columns 38-42, rows 0-22: cell (0, 1)
    cells = grid_truth({"2": torch.zeros(1, 8, 4, 6)}, [{"masks": masks}])  # stride 16
    assert cells.shape == (1, 6) == (1, grid_cells((64, 96)))
    assert cells[0, 1] == pytest.approx(GRID_STRIDE / SPATIAL_STRIDE * 5 * 23 / 32 ** 2)
    assert cells[0, [0, 2, 3, 4, 5]].abs().max() == 0
    assert grid_cells((160, 240)) == 5 * 8  # the protocol's canvas is padded to 160 x 256


def test_a_grid_truth_path_starts_each_cell_in_its_own_dimension():
    from segmentation.latent_truth import grid_truth

    config = tiny_as(TruthConfig, encoder_truth_statistic="grid")
    _, _, targets, features, (mu_plain, _), (mu, _) = posteriors_with_a_truth_path(config, 3.0,
                                                                                   n=2)
    cells = grid_truth(features, targets)
    assert cells.shape[1] == 6 and cells.abs().sum() > 0  # tiny totes: 64 x 96, 2 x 3 cells
    assert torch.allclose(mu[:, :6], mu_plain[:, :6] + 3.0 * cells, atol=1e-5)
    assert torch.allclose(mu[:, 6:], mu_plain[:, 6:])


def test_a_grid_with_more_cells_than_the_code_has_dimensions_is_refused():
    config = tiny_as(TruthConfig, encoder_truth_statistic="grid", latent_dim=4,
                     encoder_truth_gain=1.0)
    with pytest.raises(ValueError, match="latent_dim >= 6"):
        build_latent(config)
    plain = build_latent(dataclasses.replace(TINY_LATENT, latent_dim=4))
    assert type(plain.encoder) is LatentEncoder  # the paper's: no path, no cells to fit


def placed_model():
    torch.manual_seed(0)
    return build_latent(tiny_as(PlacedConfig, place_channels=2))


def test_a_placed_code_moves_only_its_own_cells_maps():
    model = placed_model()  # tiny canvas 64 x 96: 2 x 3 cells of 32 px
    injection = model.injection
    with torch.no_grad():
        injection.zero_z()  # neither the tiled z nor the placed maps move anything ...
        injection.first.weight[:, injection.channels] = 1.0  # ... but placed map 0
        injection.place.weight.zero_()
        injection.place.weight[0, 3] = 1.0  # map 0, cell (0, 0) <- dimension 3
    features = {"0": torch.randn(1, TINY_LATENT.fpn_channels, 16, 24)}  # stride 4
    z = torch.zeros(2, TINY_LATENT.latent_dim)
    z[1, 3] = 5.0
    a, b = (injection(features, z[i:i + 1])["0"] for i in range(2))
    moved = (a - b).abs().amax(dim=1)[0]  # (16, 24)
    assert moved[:8, :8].min() > 0  # cell (0, 0): rows and columns 0-7 at stride 4
    # Resized bilinearly, a cell reaches half a cell (4 px) into its neighbours, and the two
    # 3 x 3 convs 2 px further: nothing beyond moves.
    assert moved[14:, :].max() == 0 and moved[:, 14:].max() == 0


@pytest.mark.parametrize("transposed", [False, True])
def test_the_cell_a_grid_truth_names_is_the_cell_a_placed_code_moves(transposed):
    """Training transposes half its batches: the truth's cells and the injection's must be
    the same cells on either canvas."""
    model = build_latent(tiny_as(PlacedConfig, place_channels=2, place_start="grid"))
    injection = model.injection
    with torch.no_grad():
        injection.zero_z()
        injection.first.weight[:, injection.channels] = 1.0  # placed map 0 alone moves maps
    rows, cols = (96, 64) if transposed else (64, 96)  # the canvas: 3 x 2 or 2 x 3 cells
    masks = torch.zeros(2, rows, cols, dtype=torch.uint8)
    masks[0, 40:60, 34:44] = 1  # two bags meeting at column 44-45, rows 40-59: cell (1, 1)
    masks[1, 40:60, 46:56] = 1
    level = torch.zeros(1, 1, rows // 16, cols // 16)
    code = grid_truth({"2": level}, [{"masks": masks}])
    assert code.shape == (1, 6) and code[0].argmax() == (1 * (cols // 32) + 1)
    code = torch.cat([code, torch.zeros(1, 2)], dim=1)  # cell k in dimension k of 8
    features = {"0": torch.randn(1, TINY_LATENT.fpn_channels, rows // 4, cols // 4)}
    moved = (injection(features, code)["0"] - injection(features, 0 * code)["0"]).abs()
    moved = moved.amax(dim=1)[0]  # (rows / 4, cols / 4): stride 4, a cell 8 across
    assert moved[8:16, 8:16].min() > 0  # cell (1, 1)
    assert moved[:2].max() == 0 and moved[:, :2].max() == 0  # far from it: still


def test_a_placed_injection_trains_its_place_and_samples():
    model = placed_model()
    images, targets = tiny_batch(2)
    out = model(images, targets)
    sum(v for k, v in out.items() if k.startswith("loss")).backward()
    assert model.injection.place.weight.grad.abs().sum() > 0
    model.eval()
    samples = model.sample(images, 2, torch.Generator().manual_seed(0))
    assert len(samples) == 2 and all(len(s) == 2 for s in samples)


def test_a_placed_injection_is_refused_for_a_spatial_z():
    with pytest.raises(ValueError, match="spatial z needs the convs injection"):
        build_latent(tiny_as(SpatialConfig, injection="placed"))


def test_a_grid_place_start_reads_cell_k_from_dimension_k():
    config = tiny_as(PlacedConfig, place_channels=2, place_start="grid")
    place = build_latent(config).injection.place  # tiny canvas: 6 cells, 8 dimensions
    z = torch.arange(1.0, 9.0)[None]
    maps = place(z).view(2, 6)
    assert torch.equal(maps[0], z[0, :6]) and maps[1].abs().max() == 0
    with pytest.raises(ValueError, match="latent_dim >= 6"):
        build_latent(dataclasses.replace(config, latent_dim=4))
    with pytest.raises(ValueError, match="place_start must be random or grid"):
        build_latent(dataclasses.replace(config, place_start="corner"))


def test_the_tiled_z_weights_can_start_apart_from_the_placed_ones():
    config = tiny_as(PlacedConfig, place_channels=2, injection_tiled_z_std=0.0)
    injection = build_latent(config).injection
    weight = injection.first.weight
    assert weight[:, -config.latent_dim:].abs().max() == 0  # the tiled z: nothing at first
    assert weight[:, injection.channels:-config.latent_dim].std() > 0.5  # the placed maps
    with pytest.raises(ValueError, match="injection_tiled_z_std must be >= 0"):
        build_latent(dataclasses.replace(config, injection_tiled_z_std=-1.0))


def one_spot(shape, at):
    """FPN-like maps, zero but for one pixel of every channel at `at` on level "2"."""
    maps = {name: torch.zeros(1, TINY_LATENT.fpn_channels, *shape) for name in "0123"}
    maps["2"][0, :, at[0], at[1]] = 1.0
    return maps


def test_the_pooled_prior_cannot_tell_where_a_spot_is_and_the_placed_one_can():
    torch.manual_seed(0)
    pooled = LatentPrior(TINY_LATENT.fpn_channels, 4, TINY_LATENT)
    with torch.no_grad():  # its last layer starts near 0: give it weights that show a change
        torch.nn.init.normal_(pooled.mlp[-1].weight)
        a, b = (pooled(one_spot((32, 32), at))[0] for at in ((8, 8), (20, 20)))
    assert torch.allclose(a, b, atol=1e-5)  # the same spot, far from the border, moved
    placed = PlacedPrior(TINY_LATENT.fpn_channels, tiny_as(PlacedConfig, place_channels=2))
    with torch.no_grad():
        torch.nn.init.normal_(placed.mlp[-1].weight)
        a, b = (placed(one_spot((4, 6), at))[0] for at in ((0, 0), (3, 5)))  # cells (0, 0), (1, 2)
    assert (a - b).abs().max() > 1e-3


def test_a_placed_prior_trains_in_a_model_and_refuses_another_canvas_or_a_spatial_z():
    torch.manual_seed(0)
    model = build_latent(tiny_as(PlacedConfig, injection="convs", prior="placed",
                                 place_channels=2))
    assert isinstance(model.prior, PlacedPrior)
    images, targets = tiny_batch(2)
    model(images, targets)["kl"].backward()
    assert model.prior.mlp[0].weight.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="reads a grid of \\(2, 3\\) cells"):
        model.prior(one_spot((8, 6), (0, 0)))
    with pytest.raises(ValueError, match="a spatial z has a prior and an encoder per cell"):
        build_latent(tiny_as(SpatialConfig, prior="placed"))
    with pytest.raises(ValueError, match="prior must be one of pooled, levels"):
        build_latent(dataclasses.replace(TINY_LATENT, prior="cells"))
    with pytest.raises(ValueError, match="places the injection, the prior or both"):
        build_latent(tiny_as(PlacedConfig, injection="convs"))


@pytest.mark.parametrize(("config", "form"), [
    (TINY_LATENT, "text"), (dataclasses.replace(TINY_LATENT, injection="bias"), "shared"),
    (tiny_as(TruthConfig), "truth"), (tiny_as(PlacedConfig, place_channels=2), "placed"),
    (tiny_as(SpatialConfig), "spatial")])
def test_a_checkpoint_stores_its_form_and_loads_its_config_class(tmp_path, config, form):
    from segmentation.checkpoint import read

    torch.manual_seed(0)
    save(tmp_path / "m.pt", "latent", config, build_latent(config))
    assert read(tmp_path / "m.pt")["form"] == form == config.form
    _, loaded, _ = load(tmp_path / "m.pt", "latent")
    assert type(loaded) is type(config) and loaded == config


def test_a_checkpoint_written_before_forms_were_stored_reads_by_its_old_fields(tmp_path):
    """One config held every form's fields then; the form followed from which were set."""
    from segmentation.checkpoint import read

    torch.manual_seed(0)
    config = tiny_as(PlacedConfig, place_channels=2, encoder_truth_statistic="grid")
    save(tmp_path / "m.pt", "latent", config, build_latent(config))
    payload = read(tmp_path / "m.pt")
    del payload["form"]
    payload["config"]["layout"] = "global"
    torch.save(payload, tmp_path / "old.pt")
    assert load(tmp_path / "old.pt", "latent")[1] == config
    plain = {**dataclasses.asdict(TINY_LATENT), "layout": "global", "place_channels": 8,
             "place_start": "random", "encoder_truth_gain": 0.0,
             "encoder_truth_statistic": "meeting"}
    torch.save({**payload, "config": plain,
                "state_dict": build_latent(TINY_LATENT).state_dict()}, tmp_path / "text.pt")
    assert load(tmp_path / "text.pt", "latent")[1] == TINY_LATENT
    torch.save({**payload, "config": {**plain, "encoder_truth_statistic": "area"},
                "state_dict": build_latent(TINY_LATENT).state_dict()}, tmp_path / "odd.pt")
    with pytest.raises(CheckpointError, match="encoder_truth_statistic.*no place for"):
        load(tmp_path / "odd.pt", "latent")
