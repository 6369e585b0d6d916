import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from segmentation.inference import SampleRule
from segmentation.postprocess import confidence_masks, union_nms
from segmentation.prediction import SampleSet

H, W = 48, 64


def box(r0, r1, c0, c1):
    m = np.zeros((H, W), bool)
    m[r0:r1, c0:c1] = True
    return m


def sample(*masks, scores=None):
    stack = np.stack(masks) if masks else np.zeros((0, H, W), bool)
    return SampleSet(stack, np.array(scores if scores is not None else [0.9] * len(masks)))


def test_identical_samples_give_back_their_masks_and_scores():
    a, b = box(0, 20, 0, 30), box(24, 48, 32, 64)
    samples = [sample(a, b, scores=[0.9, 0.7]) for _ in range(5)]
    result = confidence_masks(samples, p=0.9)
    assert len(result.masks) == 2
    order = np.argsort(-result.scores)
    np.testing.assert_array_equal(result.masks[order[0]], a)
    np.testing.assert_array_equal(result.masks[order[1]], b)
    np.testing.assert_allclose(np.sort(result.scores), [0.7, 0.9])
    clusters, _ = union_nms(samples)
    assert len(clusters.masks) == 2
    np.testing.assert_array_equal(clusters.masks[np.argmax(clusters.scores)], a)


def test_p1_on_disagreeing_samples_keeps_only_the_common_part():
    # One bag seen as wide in one sample and narrow in the other: p = 1 keeps the overlap.
    wide, narrow = box(0, 30, 0, 40), box(0, 30, 20, 60)
    result = confidence_masks([sample(wide), sample(narrow)], p=1.0)
    assert len(result.masks) == 1
    np.testing.assert_array_equal(result.masks[0], wide & narrow)
    # Its score: mean of s_j IoU(c, m_j) = 0.9 * (600 / 1200) for both.
    assert result.scores[0] == np.float64(0.9 * (600 / 1200))


def test_a_merge_in_some_samples_is_split_at_high_p():
    left, right = box(0, 30, 0, 30), box(0, 30, 30, 60)
    merged = left | right
    samples = [sample(left, right)] * 3 + [sample(merged)]
    strict = confidence_masks(samples, p=1.0)
    assert len(strict.masks) == 2
    for m in strict.masks:
        assert not (m & left).any() or not (m & right).any()  # never across the seam


@given(seed=st.integers(0, 5000), p=st.sampled_from([0.25, 0.5, 0.75, 0.9, 1.0]),
       k=st.integers(1, 6))
@settings(max_examples=40, deadline=None)
def test_confidence_mask_invariants(seed, p, k):
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(k):
        masks = []
        for _ in range(int(rng.integers(0, 4))):
            r0, c0 = int(rng.integers(0, H - 8)), int(rng.integers(0, W - 8))
            masks.append(box(r0, r0 + int(rng.integers(8, 24)), c0, c0 + int(rng.integers(8, 30))))
        samples.append(sample(*masks, scores=rng.uniform(0.2, 1.0, len(masks)).tolist()))
    result = confidence_masks(samples, p)
    stacked = np.concatenate([s.masks for s in samples]) if any(len(s.masks) for s in samples) \
        else np.zeros((0, H, W), bool)
    owners = np.concatenate([np.full(len(s.masks), g) for g, s in enumerate(samples)])
    need = math.ceil(k * p - 1e-9)
    for mask, members in zip(result.masks, result.members, strict=True):
        assert mask.any()
        assert len({int(owners[j]) for j in members}) >= need  # from >= ceil(k p) samples
        for j in members:
            assert not (mask & ~stacked[j]).any()  # inside every mask it intersects
    total = result.masks.sum(axis=0) if len(result.masks) else np.zeros((H, W))
    assert total.max(initial=0) <= 1  # disjoint
    assert np.all(result.scores > 0.1)


@given(seed=st.integers(0, 5000))
@settings(max_examples=30, deadline=None)
def test_union_nms_outputs_contain_their_top_member(seed):
    rng = np.random.default_rng(seed)
    samples = []
    for _ in range(int(rng.integers(1, 5))):
        masks = []
        for _ in range(int(rng.integers(1, 4))):
            r0, c0 = int(rng.integers(0, H - 8)), int(rng.integers(0, W - 8))
            masks.append(box(r0, r0 + int(rng.integers(8, 24)), c0, c0 + int(rng.integers(8, 30))))
        samples.append(sample(*masks, scores=rng.uniform(0.2, 1.0, len(masks)).tolist()))
    prediction, clusters = union_nms(samples)
    stacked = np.concatenate([s.masks for s in samples])
    scores = np.concatenate([s.scores for s in samples])
    assert sorted(j for c in clusters for j in c) == list(range(len(stacked)))
    for mask, score, members in zip(prediction.masks, prediction.scores, clusters, strict=True):
        assert not (stacked[members[0]] & ~mask).any()
        assert score == scores[members[0]] == scores[list(members)].max()


def test_union_nms_keeps_the_top_member_whole_among_many():
    top = box(0, 20, 0, 20)
    shifted = box(0, 20, 4, 24)
    samples = [sample(top, scores=[0.95])] + [sample(shifted, scores=[0.5])] * 15
    prediction, clusters = union_nms(samples)
    assert len(clusters) == 1 and len(clusters[0]) == 16
    np.testing.assert_array_equal(prediction.masks[0], top | shifted)
    assert prediction.scores[0] == 0.95


def test_empty_masks_among_the_samples_are_harmless():
    a = box(0, 20, 0, 30)
    samples = [sample(a, np.zeros((H, W), bool)), sample(a), sample(a, scores=[0.8])]
    result = confidence_masks(samples, p=1.0)
    assert len(result.masks) == 1 and np.array_equal(result.masks[0], a)
    prediction, clusters = union_nms(samples)
    assert any(np.array_equal(m, a) for m in prediction.masks)
    assert len(prediction.masks) == len(clusters) == 2  # the empty mask is its own cluster


def test_samples_without_masks_give_empty_outputs_of_the_image_size():
    empty = [sample(), sample()]
    assert confidence_masks(empty, p=0.5).masks.shape == (0, H, W)
    prediction, clusters = union_nms(empty)
    assert prediction.masks.shape == (0, H, W) and clusters == ()


CELL = 8  # confidence_masks matches on 8 x 8 cells: masks of whole cells match exactly


@st.composite
def cell_sample_sets(draw):
    """k samples of rectangles on the 8 px grid of a 48 x 64 image, scores in [0.2, 1]
    (up to 9 masks a sample: with 4 the greedy's shortcuts never showed)."""
    k = draw(st.integers(1, 6))
    samples = []
    for _ in range(k):
        n = draw(st.integers(0, 9))
        masks = []
        for _ in range(n):
            r0, c0 = draw(st.integers(0, H // CELL - 1)), draw(st.integers(0, W // CELL - 1))
            r1 = draw(st.integers(r0 + 1, H // CELL))
            c1 = draw(st.integers(c0 + 1, W // CELL))
            masks.append(box(r0 * CELL, r1 * CELL, c0 * CELL, c1 * CELL))
        scores = [draw(st.floats(0.2, 1.0)) for _ in masks]
        samples.append(sample(*masks, scores=scores))
    return samples


TIE = 1e-9  # relative: candidates this close score the same (float rounding decides)


@given(samples=cell_sample_sets(), p=st.sampled_from([0.25, 0.5, 0.75, 0.9, 1.0]),
       rounding=st.sampled_from(["ceil", "floor"]))
@settings(max_examples=200, deadline=None)
def test_confidence_masks_are_the_literal_algorithm_1(samples, p, rounding):
    """On masks of whole 8 x 8 cells the pooled matching is exact: at every step the fast
    greedy must choose a best candidate of the literal algorithm (one of them where
    several score the same), with its score, and stop where no candidate scores above
    the floor; with ceil(k p) samples to a mask (the text) or int(k p) (the reference)."""
    from literal_confidence import candidates

    need = SampleRule(count=rounding).needed(len(samples), p)
    fast = confidence_masks(samples, p, need=need)
    taken = np.zeros((H, W), bool)
    for mask, score in zip(fast.masks, fast.scores, strict=True):
        found = candidates(samples, p, taken, need)
        best = max(c[0] for c in found)
        assert best > 0.1 * (1 - TIE)
        tied = [m for s, m in found if s >= best * (1 - TIE)]
        assert any(np.array_equal(mask, m) for m in tied), "not a best candidate"
        assert score == pytest.approx(best, rel=TIE)
        taken |= mask
    left = candidates(samples, p, taken, need)
    assert all(s <= 0.1 * (1 + TIE) for s, _ in left), "stopped while a candidate scored"


def test_the_literal_algorithm_on_a_hand_made_case():
    """Two samples agree on a bag, one of them also sees a second: at p = 1 only the
    agreed bag, at p = 0.5 both, each scored s |c| / |m| averaged over its members."""
    from literal_confidence import literal_confidence_masks

    a, b = box(0, 16, 0, 16), box(32, 48, 32, 64)
    samples = [sample(a, b, scores=[0.8, 0.6]), sample(a, scores=[0.4])]
    strict = literal_confidence_masks(samples, 1.0)
    assert len(strict) == 1 and np.array_equal(strict[0][0], a)
    assert strict[0][1] == pytest.approx((0.8 + 0.4) / 2)
    loose = literal_confidence_masks(samples, 0.5)
    assert [round(s, 6) for _, s in loose] == [0.8, 0.6]


def test_a_mask_in_14_of_16_samples_passes_the_references_count_not_the_texts():
    """p = 0.9 of 16 samples: the text's ceil(14.4) = 15 samples, the reference's
    int(14.4) = 14."""
    a = box(0, 16, 0, 16)
    samples = [sample(a) for _ in range(14)] + [sample() for _ in range(2)]
    assert len(confidence_masks(samples, 0.9).masks) == 0
    kept = confidence_masks(samples, 0.9, need=SampleRule(count="floor").needed(16, 0.9))
    assert len(kept.masks) == 1 and np.array_equal(kept.masks[0], a)
    with pytest.raises(ValueError, match="needs 1 to 16 samples"):
        confidence_masks(samples, 0.9, need=17)


def test_union_nms_drops_a_cluster_below_its_area_share_without_the_top_member():
    """Two masks of 256 px overlapping in 128 (pooled IoU 1/3, one cluster): pixels in more
    than 90 % of the members are the 128 shared, half the members' mean area."""
    samples = [sample(box(0, 16, 0, 16), scores=[0.9]), sample(box(0, 16, 8, 24), scores=[0.8])]
    whole, _ = union_nms(samples, threshold=0.9)
    assert whole.masks[0].sum() == 256  # the top member is kept whole
    shared, _ = union_nms(samples, threshold=0.9, keep_top=False, area_share=0.5)
    assert shared.masks[0].sum() == 128 and shared.scores.tolist() == [0.9]
    dropped, clusters = union_nms(samples, threshold=0.9, keep_top=False, area_share=0.6)
    assert len(dropped.masks) == 0 and clusters == ()
