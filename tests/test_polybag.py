import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from picksim.config import SceneConfig
from picksim.sim.polybag import (
    BagShape,
    collision_points,
    half_thickness,
    sample_bag_shape,
    segment_mesh,
)
from picksim.sim.scene import joined_shape
from picksim.sim.textures import bag_texture, product_texture, sample_product


def flat_bag(**kw) -> BagShape:
    values = dict(length=0.3, width=0.2, thickness=0.04, rim_width=0.012, rim_thickness=0.002,
                  folds=(0.0,), crease=0.5, segments=1, wrinkles=())
    values.update(kw)
    return BagShape(**values)


def test_profile_is_thick_in_the_middle_and_flat_on_the_rim():
    bag = flat_bag(folds=(0.05,))
    assert half_thickness(bag, np.array(-0.05), np.array(0.0)) == pytest.approx(0.02)
    rim = half_thickness(bag, np.array([0.149, -0.145, 0.0]), np.array([0.0, 0.0, 0.095]))
    np.testing.assert_allclose(rim, 0.001)
    crease = half_thickness(bag, np.array(0.05), np.array(0.0))
    assert crease == pytest.approx(0.001 + 0.019 * 0.5)


@given(x=st.floats(-0.15, 0.15), y=st.floats(-0.1, 0.1), seed=st.integers(0, 1000))
@settings(max_examples=200, deadline=None)
def test_profile_stays_between_rim_and_full_thickness(x, y, seed):
    bag = sample_bag_shape(SceneConfig(), np.random.default_rng(seed), 0.3, 0.2, 0.04)
    h = float(half_thickness(bag, np.array(x), np.array(y)))
    assert bag.rim_thickness / 2 <= h <= bag.thickness / 2 + 3 * SceneConfig().wrinkle_amplitude


@pytest.mark.parametrize("seed", range(5))
def test_segment_meshes_are_closed_and_cover_the_bag(seed):
    bag = sample_bag_shape(SceneConfig(segmented_share=1.0), np.random.default_rng(seed),
                           0.32, 0.22, 0.03)
    bounds = bag.segment_bounds
    assert bag.segments == len(bounds) >= 2
    assert bounds[0][0] == pytest.approx(-0.16) and bounds[-1][1] == pytest.approx(0.16)
    for (_, hi), (lo, _) in zip(bounds[:-1], bounds[1:], strict=True):
        assert hi == lo
    volume = 0.0
    for lo, hi in bounds:
        mesh = segment_mesh(bag, lo, hi)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume > 0  # outward normals
        volume += mesh.volume
        uv = np.asarray(mesh.visual.uv)
        assert uv.min() >= 0 and uv.max() <= 1
        hull = collision_points(mesh)
        assert hull[:, 0].min() == pytest.approx(lo, abs=1e-5)
        assert hull[:, 0].max() == pytest.approx(hi, abs=1e-5)
    assert 0.5 * 0.32 * 0.22 * 0.03 < volume < 0.32 * 0.22 * 0.03


def test_each_compartment_of_a_joined_pack_is_shaped_as_its_bag():
    bag = flat_bag(length=0.2, folds=(0.03,))
    gap = 0.004
    pack = joined_shape(bag, bag, gap)
    assert pack.length == pytest.approx(0.404)
    assert pack.segment_bounds == [(-0.202, -0.002), (0.002, 0.202)]
    x = np.linspace(-0.099, 0.099, 41)
    y = np.zeros_like(x)
    single = half_thickness(bag, x, y)
    for shift in (-0.102, 0.102):  # the compartments' centres
        np.testing.assert_allclose(half_thickness(pack, x + shift, y), single, atol=1e-12)


def test_a_joined_pack_shows_its_product_once_per_compartment():
    product = dataclasses.replace(  # a print and a label that show any stretch or shift
        sample_product(np.random.default_rng(1), (0.2, 0.2, 0.03, 0.3), 0.0),
        print_kind="checks", print_period=12.0, label=(0.2, 0.3, 0.4, 0.45))
    image = product_texture(product)
    n = image.shape[0]
    single = bag_texture(image, flat_bag(length=0.2, width=0.2), 0.0, 0.0)
    pack = bag_texture(image, joined_shape(flat_bag(length=0.2, width=0.2),
                                           flat_bag(length=0.2, width=0.2), 0.004), 0.0, 0.0)
    assert single.shape == (n, n, 3) and pack.shape == (n, 2 * n, 3)
    # Without rim or folds, each half is the single bag's texture, up to the 2 % stretch
    # the gap puts on the columns.
    for half in (pack[:, :n], pack[:, n:]):
        assert np.abs(half.astype(int) - single.astype(int)).mean() < 4  # one stretched: 6-11


def test_a_joined_packs_meshes_are_closed_and_leave_the_gap_open():
    pack = joined_shape(flat_bag(length=0.2), flat_bag(length=0.2), 0.004)
    for lo, hi in pack.segment_bounds:
        mesh = segment_mesh(pack, lo, hi)
        assert mesh.is_watertight and mesh.volume > 0
        hull = collision_points(mesh)
        assert hull[:, 0].min() == pytest.approx(lo) and hull[:, 0].max() == pytest.approx(hi)
