import numpy as np
import pytest
import torch

from segmentation.inference import (
    REFERENCE_RULE,
    SampleRule,
    combine,
    detection_set,
    image_seed,
    predict,
    score_floor,
)
from segmentation.prediction import SampleSet


def test_image_seed_follows_the_bytes_and_the_run_seed():
    rng = np.random.default_rng(0)
    color = rng.integers(0, 255, (8, 12, 3), dtype=np.uint8)
    height = rng.uniform(0, 0.1, (8, 12)).astype(np.float32)
    seed = image_seed(3, color, height)
    assert seed == image_seed(3, color.copy(), height.copy())
    assert 0 <= seed < 2**63
    assert seed != image_seed(4, color, height)
    bumped = height.copy()
    bumped[0, 0] += 0.001
    assert seed != image_seed(3, color, bumped)


def test_detection_set_keeps_scores_from_the_cut_off_and_thresholds_masks():
    soft = torch.zeros(3, 1, 4, 4)
    soft[:, 0, :2] = 0.8  # the top half is inside every mask
    found = detection_set({"scores": torch.tensor([0.9, 0.5, 0.49]), "masks": soft})
    assert found.scores.tolist() == pytest.approx([0.9, 0.5])
    assert found.masks.shape == (2, 4, 4) and found.masks[:, :2].all()
    assert not found.masks[:, 2:].any()


def test_combine_rejects_a_mode_that_draws_no_samples_and_predict_needs_a_generator():
    samples = (SampleSet(np.ones((1, 4, 4), bool), np.ones(1)),) * 2
    assert combine(samples, "confidence", 0.9).masks.shape == (1, 4, 4)
    with pytest.raises(ValueError, match="confidence or union"):
        combine(samples, "mean", 0.9)
    with pytest.raises(ValueError, match="needs a generator"):
        predict(torch.nn.Identity(), torch.zeros(4, 4, 4), "union")
    with pytest.raises(ValueError, match="unknown mode"):
        predict(torch.nn.Identity(), torch.zeros(4, 4, 4), "vote")


def test_sample_rules_count_samples_as_written():
    text, reference = SampleRule(), REFERENCE_RULE
    assert [text.needed(16, p) for p in (0.9, 0.5, 1.0, 0.01)] == [15, 8, 16, 1]
    assert [reference.needed(16, p) for p in (0.9, 0.5, 1.0, 0.01)] == [14, 8, 16, 1]
    assert reference.floor("confidence") == 0.1 and reference.floor("union") == 0.01
    assert reference.floor("mean") == text.floor("confidence") == 0.5
    with pytest.raises(ValueError, match="count must be"):
        SampleRule(count="round")


def test_the_reference_rule_lets_low_scoring_detections_into_the_merge():
    """Two samples agree on one bag scored 0.3: below the text's floor, above the
    reference's."""
    samples = (SampleSet(np.ones((1, 8, 8), bool), np.array([0.3])),) * 2  # whole 8 x 8 cells
    assert len(combine(samples, "confidence", 0.9).masks) == 0
    assert len(combine(samples, "confidence", 0.9, REFERENCE_RULE).masks) == 1
    assert len(combine(samples, "union", 0.9).masks) == 0
    assert len(combine(samples, "union", 0.9, REFERENCE_RULE).masks) == 1


def test_a_score_floor_holds_only_while_inside_so_a_shared_model_keeps_its_own():
    model = torch.nn.Module()
    model.roi_heads = torch.nn.Module()
    model.roi_heads.score_thresh = 0.05
    with score_floor(model, 0.1):
        assert model.roi_heads.score_thresh == 0.1
        with score_floor(model, 0.01):  # never below what is in force
            assert model.roi_heads.score_thresh == 0.1
        assert model.roi_heads.score_thresh == 0.1
    assert model.roi_heads.score_thresh == 0.05
    with pytest.raises(RuntimeError), score_floor(model, 0.5):
        raise RuntimeError("a failed prediction")
    assert model.roi_heads.score_thresh == 0.05
