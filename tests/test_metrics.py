import contextlib
import copy
import io
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from segmentation.metrics import (
    CORRECT_IOU,
    _overlap_matrix,
    best_overlaps,
    circle_double_pick_rate,
    double_pick_sites,
    generalized_energy_distance,
    iop_quantiles,
    label_map,
    pickable_area,
    roc_auc,
    sample_diversity,
    set_distance,
    summarize,
    truths_found,
)

H, W = 40, 60


def rle(mask):
    r = mask_utils.encode(np.asfortranarray(mask.astype(np.uint8)))
    return {"size": r["size"], "counts": r["counts"].decode("ascii")}


def box(r0, r1, c0, c1):
    m = np.zeros((H, W), bool)
    m[r0:r1, c0:c1] = True
    return m


def coco_of(gt_masks_per_image):
    images, anns = [], []
    for image_id, masks in enumerate(gt_masks_per_image, start=1):
        images.append({"id": image_id, "width": W, "height": H, "file_name": f"{image_id}.png"})
        for m in masks:
            r = rle(m)
            anns.append({"id": len(anns) + 1, "image_id": image_id, "category_id": 1,
                         "iscrowd": 0, "segmentation": r, "area": float(m.sum()),
                         "bbox": [float(v) for v in mask_utils.toBbox(r)]})
    coco = COCO()
    coco.dataset = {"images": images, "annotations": anns,
                    "categories": [{"id": 1, "name": "bag"}]}
    with contextlib.redirect_stdout(io.StringIO()):
        coco.createIndex()
    return coco


def result(image_id, mask, score):
    return {"image_id": image_id, "category_id": 1, "segmentation": rle(mask), "score": score}


@given(seed=st.integers(0, 10_000))
@settings(max_examples=15, deadline=None)
def test_ap_with_iou_equals_plain_cocoeval(seed):
    rng = np.random.default_rng(seed)
    gts, results = [], []
    for image_id in (1, 2):
        masks = []
        for _ in range(int(rng.integers(1, 4))):
            r0, c0 = int(rng.integers(0, H - 10)), int(rng.integers(0, W - 10))
            masks.append(box(r0, r0 + int(rng.integers(5, 10)), c0, c0 + int(rng.integers(5, 10))))
        gts.append(masks)
        for _ in range(int(rng.integers(1, 5))):
            r0, c0 = int(rng.integers(0, H - 12)), int(rng.integers(0, W - 12))
            results.append(result(image_id, box(r0, r0 + int(rng.integers(4, 12)), c0,
                                                c0 + int(rng.integers(4, 12))),
                                  float(rng.uniform())))
    coco = coco_of(gts)
    frozen = copy.deepcopy(results)
    ours = summarize(coco, results, "iou")["AP"]
    assert results == frozen  # the caller's results are untouched
    with contextlib.redirect_stdout(io.StringIO()):
        plain = COCOeval(coco, coco.loadRes(copy.deepcopy(results)), iouType="segm")
        plain.evaluate()
        plain.accumulate()
        plain.summarize()
    expected = max(plain.stats[0], 0.0)  # pycocotools reports -1 where nothing is defined
    assert ours == pytest.approx(expected, abs=1e-9)


def test_iop_and_iog_by_hand():
    left, right = box(0, 20, 0, 20), box(0, 20, 20, 40)
    inside = box(5, 10, 5, 10)
    both = box(0, 20, 0, 40)
    np.testing.assert_allclose(_overlap_matrix(inside[None], left[None], "iop"), [[1.0]])
    np.testing.assert_allclose(_overlap_matrix(both[None], np.stack([left, right]), "iog"),
                               [[1.0, 1.0]])
    np.testing.assert_allclose(_overlap_matrix(both[None], np.stack([left, right]), "iop"),
                               [[0.5, 0.5]])
    coco = coco_of([[left, right]])
    merged = [result(1, both, 0.9)]
    # Under IoG the merged mask covers each bag fully: it matches one of them at every
    # threshold; under IoP it is half inside either, so it matches only at IoP >= 0.50,
    # one threshold of ten: recall 0.5 there, AR 0.05.
    assert summarize(coco, merged, "iog")["AR"] == pytest.approx(0.5)
    assert summarize(coco, merged, "iop")["AR"] == pytest.approx(0.05)
    assert summarize(coco, [result(1, inside, 0.9)], "iop")["AR"] == pytest.approx(0.5)


def test_mr_at_hp_by_hand():
    a, b = box(0, 10, 0, 10), box(20, 30, 20, 30)
    coco = coco_of([[a, b]])
    # One perfect mask and one on nothing, scored lower: precision 1 up to recall 0.5.
    results = [result(1, a, 0.9), result(1, box(0, 10, 40, 50), 0.8)]
    assert summarize(coco, results, "iou")["MR@HP"] == pytest.approx(0.5)
    # The wrong mask first: precision at recall 0.5 is 0.5 < 0.75, so MR@HP is 0.
    results = [result(1, a, 0.5), result(1, box(0, 10, 40, 50), 0.8)]
    assert summarize(coco, results, "iou")["MR@HP"] == 0.0
    assert summarize(coco, [], "iou") == {"AP": 0.0, "AR": 0.0, "MR@HP": 0.0}


def test_circle_dpr_on_merged_perfect_and_empty_predictions():
    gt = np.zeros((H, W), np.int32)
    gt[:, :30], gt[:, 30:] = 1, 2
    merged = np.ones((1, H, W), bool)
    perfect = np.stack([gt == 1, gt == 2])
    d_merged = circle_double_pick_rate(merged, gt, radius_px=4.0, samples=4000)
    assert d_merged.inside_one > 0 and 0 < d_merged.rate < 0.5
    # A circle of radius 4 straddles the boundary when its centre is within 4 px of it.
    assert d_merged.rate == pytest.approx(8 / 52, abs=0.04)
    assert circle_double_pick_rate(perfect, gt, 4.0).rate == 0.0
    empty = circle_double_pick_rate(np.zeros((0, H, W), bool), gt, 4.0)
    assert empty.inside_one == 0 and math.isnan(empty.rate)



def test_pickable_area_pools_areas_over_images():
    truths = [np.stack([box(0, 10, 0, 10), box(0, 10, 10, 20)]), np.stack([box(0, 20, 0, 20)])]
    halves = [truths[0][:1], np.stack([box(0, 20, 0, 10)])]  # 100 + 200 of 200 + 400 px
    assert pickable_area(truths, truths) == 1.0
    assert pickable_area(halves, truths) == pytest.approx(0.5)
    twice = [np.concatenate([t, t]) for t in truths]  # overlapping masks count twice
    assert pickable_area(twice, truths) == pytest.approx(2.0)
    assert math.isnan(pickable_area([np.zeros((0, H, W), bool)], [np.zeros((0, H, W), bool)]))


def test_roc_auc_and_best_overlaps():
    assert roc_auc(np.array([0.9, 0.8, 0.3, 0.1]), np.array([1, 1, 0, 0], bool)) == 1.0
    assert roc_auc(np.array([0.1, 0.2, 0.8, 0.9]), np.array([1, 1, 0, 0], bool)) == 0.0
    assert math.isnan(roc_auc(np.array([0.5]), np.array([True])))
    a, b = box(0, 10, 0, 10), box(20, 30, 20, 30)
    iou, iop = best_overlaps(np.stack([a, box(0, 10, 5, 15), box(0, 10, 40, 50)]),
                             np.stack([a, b]))
    assert iou.tolist() == pytest.approx([1.0, 50 / 150, 0.0])
    assert iop.tolist() == pytest.approx([1.0, 0.5, 0.0])
    assert (iou >= CORRECT_IOU).tolist() == [True, False, False]


def test_iop_quantiles():
    gt = np.stack([box(0, 20, 0, 20)])
    preds = np.stack([box(0, 10, 0, 10), box(0, 20, 10, 30)])  # IoP 1.0 and 0.5
    assert iop_quantiles(best_overlaps(preds, gt)[1], (0.0, 1.0)) == [0.5, 1.0]
    assert all(math.isnan(q) for q in iop_quantiles(np.zeros(0)))


def test_set_distance_and_diversity():
    a, b = box(0, 10, 0, 10), box(20, 30, 20, 30)
    same = np.stack([a, b])
    assert set_distance(same, same[::-1]) == 0.0
    assert set_distance(same, a[None]) == pytest.approx(0.5)
    assert set_distance(same, np.zeros((0, H, W), bool)) == 1.0
    assert sample_diversity([same, same, same]) == 0.0
    assert sample_diversity([same, a[None]]) == pytest.approx(0.5)
    assert generalized_energy_distance([same, same], [same]) == 0.0
    assert generalized_energy_distance([a[None]], [same]) == pytest.approx(1.0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(0, 4), min_size=0, max_size=5), st.integers(0, 2**31 - 1))
def test_diversity_from_one_count_equals_the_mean_of_pairwise_set_distances(sizes, seed):
    rng = np.random.default_rng(seed)
    sets = [rng.random((n, 12, 9)) < rng.uniform(0.05, 0.6) for n in sizes]
    pairs = [set_distance(sets[i], sets[j]) for i in range(len(sets))
             for j in range(i + 1, len(sets))]
    assert sample_diversity(sets) == (float(np.mean(pairs)) if pairs else 0.0)
    truth = [rng.random((3, 12, 9)) < 0.3]
    if sets:
        assert generalized_energy_distance(sets, truth, diversity=sample_diversity(sets)) == \
            generalized_energy_distance(sets, truth)


def test_opencv_erosion_and_dilation_match_scipy():
    from scipy import ndimage

    from segmentation.metrics import dilate, disc, erode
    rng = np.random.default_rng(3)
    masks = ndimage.binary_opening(rng.random((4, 40, 50)) < 0.7, np.ones((1, 3, 3)))
    for radius in (1, 2.5, 4.8):
        expected = np.stack([ndimage.binary_erosion(m, disc(radius), border_value=0)
                             for m in masks])
        assert np.array_equal(erode(masks, radius), expected)
        grown = np.stack([ndimage.binary_dilation(m, disc(radius)) for m in masks])
        assert np.array_equal(dilate(masks, radius), grown)
    assert erode(np.zeros((0, 5, 5), bool), 2).shape == (0, 5, 5)


def test_best_overlaps_from_one_intersection():
    from segmentation.metrics import best_overlaps
    left, right = box(0, 10, 0, 10), box(0, 10, 10, 20)
    inside, both = box(2, 6, 2, 6), box(0, 10, 0, 20)
    iou, iop = best_overlaps(np.stack([inside, both]), np.stack([left, right]))
    np.testing.assert_allclose(iou, [16 / 100, 100 / 200])
    np.testing.assert_allclose(iop, [1.0, 0.5])
    none_iou, none_iop = best_overlaps(np.stack([inside]), np.zeros((0, *inside.shape), bool))
    assert none_iou.tolist() == [0.0] and none_iop.tolist() == [0.0]


def test_double_pick_sites_lie_along_the_seam_of_a_merge_only():
    gt = np.zeros((40, 60), int)
    gt[5:35, 5:30], gt[5:35, 30:55] = 1, 2
    one, double = double_pick_sites((gt == 1)[None], gt, 4.8)
    assert one.any() and not double.any()  # a perfect mask: cups touch one bag
    one, double = double_pick_sites((gt > 0)[None], gt, 4.8)
    cols = np.flatnonzero(double.any(axis=0))
    assert double.any() and (double <= one).all()
    assert cols.min() >= 30 - 5 and cols.max() <= 30 + 5  # within a cup radius of the seam


def test_label_map_gives_an_overlap_to_the_earlier_mask():
    a, b = box(0, 10, 0, 10), box(5, 15, 5, 15)
    labels = label_map(np.stack([a, b]))
    assert labels[7, 7] == 1 and labels[12, 12] == 2 and labels[0, 0] == 1
    assert labels[30, 30] == 0 and label_map(np.zeros((0, H, W), bool)).shape == (H, W)


def test_a_truth_is_found_by_a_mask_of_iou_at_least_a_half():
    truths = np.zeros((3, 4, 8), bool)
    truths[0, :, :4] = truths[1, :, 4:] = True  # two halves; the third truth is empty
    half_of_first = np.zeros((1, 4, 8), bool)
    half_of_first[0, :, :2] = True  # IoU 0.5 with the first
    merged = truths[0:1] | truths[1:2]  # IoU 0.5 with each half
    assert truths_found(half_of_first, truths).tolist() == [True, False, False]
    assert truths_found(merged, truths).tolist() == [True, True, False]
    assert truths_found(np.zeros((0, 4, 8), bool), truths).tolist() == [False] * 3
