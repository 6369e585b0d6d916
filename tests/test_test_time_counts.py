"""experiments/test_time_counts.py: the counts it sets are the ones a forward pass uses,
and a name that is no shipped segmenter ends in one line and exit 2."""

import subprocess
import sys

import torch
from experiment_script import load_script
from tiny import TINY

from picksim.provenance import ROOT
from segmentation.maskrcnn import build_maskrcnn

counts = load_script("test_time_counts")


def test_the_set_counts_bound_what_the_model_returns():
    model = build_maskrcnn(TINY).eval()
    counts.set_counts(model, detections=3, pre_nms=20, post_nms=10)
    assert model.rpn.pre_nms_top_n() == 20 and model.rpn.post_nms_top_n() == 10
    torch.manual_seed(0)
    with torch.inference_mode():
        images = [torch.rand(4, *TINY.image_size)]
        features = model.backbone(model.transform(images)[0].tensors)
        proposals = model.rpn(model.transform(images)[0], features)[0][0]
        found = model(images)[0]
    assert len(proposals) <= 10 and len(found["boxes"]) <= 3
    assert ("reference", 100, 1000, 1000) in counts.SETTINGS  # the reference's own counts


def test_an_unknown_model_is_one_line_and_exit_2():
    result = subprocess.run([sys.executable, "experiments/test_time_counts.py", "--models",
                             "mrcnn"], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2 and "mrcnn" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
