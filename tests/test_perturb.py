import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.bench.perturb import (
    PerturbedOracle,
    bled_masks,
    merged_masks,
    split_masks,
    touching_pairs,
)
from picksim.config import SceneConfig
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import Observation

GRID = TopDownGrid.from_config(SceneConfig())


def two_bags(gap: int = 0) -> np.ndarray:
    """Bag 1 left, bag 2 right of a vertical seam at column 100 (+ gap), bag 3 far away."""
    ids = np.zeros((GRID.rows, GRID.cols), np.int32)
    ids[40:100, 40:100] = 1
    ids[40:100, 100 + gap:160 + gap] = 2
    ids[120:150, 200:230] = 3
    return ids


def observation(ids: np.ndarray) -> Observation:
    return Observation(color=np.full((*ids.shape, 3), 7, np.uint8),
                       height=(ids > 0).astype(np.float32) * 0.03, instances=ids,
                       observed=np.ones(ids.shape, bool), cameras=(), grid=GRID)


def test_touching_pairs_are_found_once_and_diagonals_count():
    assert touching_pairs(two_bags()) == [(1, 2)]
    assert touching_pairs(two_bags(gap=1)) == []
    ids = np.zeros((5, 5), np.int32)
    ids[0, 0], ids[1, 1] = 1, 2  # corners touch
    assert touching_pairs(ids) == [(1, 2)]


def test_merge_of_two_known_bags():
    ids = two_bags()
    merged = merged_masks(ids, 1.0, np.random.default_rng(0))
    assert len(merged) == 2  # {1, 2} and {3}
    np.testing.assert_array_equal(merged[0], np.isin(ids, [1, 2]))
    np.testing.assert_array_equal(merged[1], ids == 3)
    kept = merged_masks(ids, 0.0, np.random.default_rng(0))
    assert len(kept) == 3
    assert all((m == (ids == i)).all() for m, i in zip(kept, (1, 2, 3), strict=True))


def test_merge_closes_the_seam_but_never_takes_a_third_bag():
    ids = two_bags(gap=4)  # a 4 px strip of floor (columns 100-103) between bags 1 and 2
    ids[:] = np.where(ids == 3, 0, ids)
    ids[40:100, 98:100] = 1  # bag 1 touches bag 2 along rows 40-50 only
    ids[40:50, 100:104] = 1
    ids[65:70, 101:103] = 3  # a sliver of bag 3 inside the gap, touching neither
    merged = merged_masks(ids, 1.0, np.random.default_rng(0))
    assert len(merged) == 2
    joined = merged[0]
    assert joined[80, 100] and joined[80, 103]  # the floor in the seam is filled
    assert not joined[66, 101]  # bag 3's pixels stay bag 3's
    assert (merged[1] == (ids == 3)).all()


@given(q=st.floats(0.0, 1.0), seed=st.integers(0, 2**32 - 1))
@settings(max_examples=30, deadline=None)
def test_merged_masks_partition_the_bags(q, seed):
    ids = two_bags()
    masks = merged_masks(ids, q, np.random.default_rng(seed))
    covered = masks.astype(int).sum(axis=0)
    assert (covered[ids > 0] == 1).all()  # every bag pixel in exactly one mask
    assert len(masks) in (2, 3)


def test_bleed_of_known_width_grows_over_neighbours_not_the_floor():
    ids = two_bags()
    bled = bled_masks(ids, 3)
    left = bled[0]
    assert left[70, 100:103].all() and not left[70, 103]  # 3 px into bag 2
    assert not left[70, 37:40].any()  # not onto the floor
    assert (left & (ids == 1)).sum() == (ids == 1).sum()


def test_split_cuts_a_bag_in_two_halves_across_its_long_axis():
    ids = np.zeros((GRID.rows, GRID.cols), np.int32)
    ids[40:80, 20:120] = 1  # 100 px long along columns
    halves = split_masks(ids)
    assert len(halves) == 2
    assert sorted(h.sum() for h in halves) == [2000, 2000]
    cols = [np.nonzero(h)[1] for h in halves]
    assert {c.max() for c in cols} == {69, 119}  # the cut runs across the length


def test_perturbed_oracle_is_deterministic_per_observation_and_checks_its_input():
    ids = np.zeros((GRID.rows, GRID.cols), np.int32)
    for k in range(12):  # a row of touching strips: 11 touching pairs
        ids[20:140, 10 + 18 * k:28 + 18 * k] = k + 1
    obs = observation(ids)
    oracle = PerturbedOracle("merge", merge=0.5, seed=1)
    first, again = oracle.predict(obs), PerturbedOracle("merge", merge=0.5, seed=1).predict(obs)
    np.testing.assert_array_equal(first.masks, again.masks)
    others = {len(PerturbedOracle("merge", 0.5, seed=s).predict(obs).masks) for s in range(8)}
    assert len(others) > 1  # the run seed matters
    with pytest.raises(ValueError):
        PerturbedOracle("merge", merge=1.5)
    with pytest.raises(ValueError):
        PerturbedOracle("bleed", bleed=0)
