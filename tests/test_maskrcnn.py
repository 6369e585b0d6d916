import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from tiny import TINY, tiny_batch

from segmentation.checkpoint import CheckpointError, load, save
from segmentation.maskrcnn import ModelConfig, build_maskrcnn, image_tensor
from segmentation.segmenter import MaskRCNNSegmenter


def test_outputs_have_torchvisions_shapes():
    torch.manual_seed(0)
    model = build_maskrcnn(TINY)
    images, targets = tiny_batch(2)
    losses = model(images, targets)
    assert set(losses) == {"loss_classifier", "loss_box_reg", "loss_mask", "loss_objectness",
                           "loss_rpn_box_reg"}
    model.eval()
    model.roi_heads.score_thresh = 0.0  # an untrained model's scores: keep its detections
    with torch.no_grad():
        out = model(images[:1])[0]
    n = len(out["scores"])
    assert n > 0  # shapes of an empty output would say nothing
    assert out["boxes"].shape == (n, 4) and out["masks"].shape == (n, 1, 64, 96)
    assert out["masks"].dtype == torch.float32 and n <= TINY.detections
    assert isinstance(model.backbone.body.bn1, torch.nn.GroupNorm)
    assert model.transform.min_size == (64,) and model.transform.max_size == 96


def test_image_tensor():
    color = torch.full((3, 5, 3), 255, dtype=torch.uint8)
    height = torch.full((3, 5), 0.2)
    x = image_tensor(color, height)
    assert x.shape == (4, 3, 5) and x[:3].max() == 1.0 and x[3].max() == pytest.approx(0.2)


@pytest.mark.slow
def test_a_short_overfit_lowers_the_loss():
    torch.manual_seed(0)
    model = build_maskrcnn(TINY)
    images, targets = tiny_batch(4)
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(50):
        loss = sum(model(images, targets).values())
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(float(loss.detach()))
    assert np.mean(losses[-5:]) < 0.6 * np.mean(losses[:5])


def test_checkpoint_round_trip_and_errors(tmp_path):
    torch.manual_seed(0)
    model = build_maskrcnn(TINY).eval()
    path = tmp_path / "m.pt"
    save(path, "maskrcnn", TINY, model, {"iterations": 0})
    loaded, config, meta = load(path, "maskrcnn")
    assert config == TINY and meta == {"iterations": 0, "stored_as": "fp32"}
    x = [tiny_batch(1)[0][0]]
    with torch.no_grad():
        assert torch.equal(model.backbone(x[0][None])["0"], loaded.backbone(x[0][None])["0"])
    with pytest.raises(CheckpointError, match="holds a maskrcnn model, not latent"):
        load(path, "latent")
    (tmp_path / "bad.pt").write_bytes(b"garbage")
    with pytest.raises(CheckpointError, match="corrupt"):
        load(tmp_path / "bad.pt", "maskrcnn")
    with pytest.raises(CheckpointError, match="does not exist"):
        load(tmp_path / "none.pt", "maskrcnn")
    payload = torch.load(path, weights_only=True)
    del payload["state_dict"]["roi_heads.box_predictor.cls_score.weight"]
    torch.save(payload, tmp_path / "partial.pt")
    with pytest.raises(CheckpointError, match="1 missing"):
        load(tmp_path / "partial.pt", "maskrcnn")


def test_segmenter_returns_a_prediction(monkeypatch):
    monkeypatch.setattr("segmentation.inference.MIN_SCORE", 0.0)  # an untrained model's scores
    torch.manual_seed(0)
    segmenter = MaskRCNNSegmenter(build_maskrcnn(TINY))
    obs = SimpleNamespace(color=np.zeros((64, 96, 3), np.uint8),
                          height=np.zeros((64, 96), np.float32))
    prediction = segmenter.predict(obs)
    # The segmenter's masks are the model's own detections, thresholded at 0.5.
    with torch.no_grad():
        raw = segmenter.model([torch.zeros(4, 64, 96)])[0]
    assert len(prediction.masks) == len(raw["scores"]) > 0
    np.testing.assert_array_equal(prediction.masks, raw["masks"][:, 0].numpy() > 0.5)
    np.testing.assert_allclose(prediction.scores, raw["scores"].numpy())


@pytest.mark.slow
def test_picksim_run_takes_a_maskrcnn_checkpoint(tmp_path):
    torch.manual_seed(0)
    save(tmp_path / "m.pt", "maskrcnn", ModelConfig(), build_maskrcnn(ModelConfig()))
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "run", "--model", "maskrcnn",
                             "--weights", str(tmp_path / "m.pt"), "--grasps", "2",
                             "--workers", "1", "--out", str(tmp_path / "run")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["model"] == "maskrcnn (m.pt)" and summary["attempts"] >= 2
