import json
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from picksim.config import SceneConfig
from picksim.robot.gripper import CUP_RADIUS
from picksim.sim.dataset import generate
from segmentation.checkpoint import load, save
from segmentation.data import ToteDataset
from segmentation.eval_figures import tables, write_report
from segmentation.evaluate import evaluate, predict_split
from segmentation.inference import SampleRule
from segmentation.latent import LatentConfig
from segmentation.latent_build import build_latent
from segmentation.maskrcnn import ModelConfig, build_maskrcnn
from segmentation.segmenter import LatentSegmenter


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    generate(out, 3, "train=1,val=2", seed=2, config=SceneConfig(bags_min=6, bags_max=8),
             progress=False)
    return out


def test_the_oracle_scores_perfectly(data, tmp_path):
    doc = evaluate(data, "val", "oracle", tmp_path, progress=False, cup_radius_m=CUP_RADIUS)
    row = doc["rows"]["Oracle"]
    assert row["AP"] == pytest.approx(1.0) and row["MR_HP"] == pytest.approx(1.0)
    assert row["circle_dpr"] == 0.0 and row["pickable_area"] == pytest.approx(1.0)
    assert row["iop_quantiles"]["0.05"] == pytest.approx(1.0)
    assert "| Oracle | 100.0 | 100.0 | 100.0 |" in tables(doc)
    results = json.loads((tmp_path / row["predictions_file"]).read_text())
    assert {r["image_id"] for r in results} == {2, 3} and all(r["score"] == 1 for r in results)


@pytest.mark.slow
def test_models_are_cached_and_rows_accumulate(data, tmp_path):
    torch.manual_seed(0)
    save(tmp_path / "m.pt", "maskrcnn", ModelConfig(), build_maskrcnn(ModelConfig()))
    save(tmp_path / "l.pt", "latent", LatentConfig(), build_latent(LatentConfig()))
    out = tmp_path / "eval"
    evaluate(data, "val", "maskrcnn", out, tmp_path / "m.pt", progress=False,
             cup_radius_m=CUP_RADIUS)
    doc = evaluate(data, "val", "latent", out, tmp_path / "l.pt", samples=2, progress=False,
                   cup_radius_m=CUP_RADIUS)
    assert set(doc["rows"]) == {"MaskRCNN", "Latent Confidence Mask", "Latent Union NMS",
                                "Latent Prior Mean"}
    assert set(doc["curves"]["latent:confidence"]) >= {"0.1", "0.9", "1"}
    assert set(doc["curves"]["maskrcnn:erosion"]) == {"1", "2", "3", "4", "6"}
    cache = next((out / "cache").glob("latent-*.jsonl"))
    lines = cache.read_text().splitlines()
    assert len(lines) == 2 and len(json.loads(lines[0])["samples"]) == 2
    again = evaluate(data, "val", "latent", out, tmp_path / "l.pt", samples=2, progress=False,
                     cup_radius_m=CUP_RADIUS)
    assert cache.read_text().splitlines() == lines  # the model did not run again
    assert again["rows"]["Latent Union NMS"] == doc["rows"]["Latent Union NMS"]
    _, written = write_report(again, out)
    assert len(written) == 3 and all(p.stat().st_size > 1000 for p in written)
    with pytest.raises(ValueError, match="another data set or split"):
        evaluate(data, "train", "oracle", out, progress=False, cup_radius_m=CUP_RADIUS)


def test_eval_command_errors(data, tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "picksim.cli", "eval", "--data", str(data),
                               "--out", str(tmp_path / "e"), *args], capture_output=True,
                              text=True)
    for args, message in [(["--model", "latent", "--p", "0"], "--p must lie in (0, 1]"),
                          (["--model", "maskrcnn", "--mode", "union"], "latent only"),
                          (["--model", "latent", "--weights", "/no/l.pt"], "/no/l.pt does not"),
                          (["--model", "oracle", "--split", "test"], "no annotations for split")]:
        result = run(*args)
        assert result.returncode == 2, args
        assert message in result.stderr and "Traceback" not in result.stderr


def test_eval_draws_the_samples_the_robots_segmenter_draws(data, tmp_path):
    # An untrained model scores below the text rule's 0.5: both sides keep every detection
    # the box head passes (its own 0.05), and this seed's model has some.
    torch.manual_seed(3)
    save(tmp_path / "l.pt", "latent", LatentConfig(), build_latent(LatentConfig()))
    dataset = ToteDataset(data, "val")
    cached = predict_split(dataset, "latent", tmp_path / "l.pt", 2, 7, tmp_path / "c.jsonl",
                           progress=False, floor=0.0)
    color, height = dataset.arrays(0)
    keep_all = SampleRule(confidence_floor=0.0, union_floor=0.0)
    segmenter = LatentSegmenter(load(tmp_path / "l.pt", "latent")[0], "union", samples=2, seed=7,
                                rule=keep_all)
    robot = segmenter.predict(SimpleNamespace(color=color, height=height)).samples
    assert sum(len(s.masks) for s in robot) > 0
    for ours, theirs in zip(cached[0].samples, robot, strict=True):
        assert np.array_equal(ours.masks, theirs.masks)
        assert np.allclose(ours.scores, theirs.scores)
