import hashlib
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import ndimage

import picksim.sim.scene as scene_module
from picksim.config import SceneConfig
from picksim.sim.camera import back_project, body_of_segmentation, camera_rig
from picksim.sim.compartments import compartment_labels
from picksim.sim.dataset import render_scene
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import Viewer
from picksim.sim.scene import (
    SceneError,
    build_scene,
    escaped_bodies,
    join_pairs,
    layer_capacity,
    layout_slots,
    next_along_length,
    plan_scene,
    sample_contents,
    spawn_poses,
    whole_layer_count,
)


def digest(observation) -> str:
    h = hashlib.sha256()
    for array in (observation.color, observation.height, observation.instances,
                  *(c.depth for c in observation.cameras)):
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()


DIGEST_SCRIPT = """
import hashlib, numpy as np
from picksim.sim.bullet import BulletSim
from picksim.config import SceneConfig
from picksim.sim.dataset import render_scene
with BulletSim(1 / 120) as sim:
    obs, _ = render_scene(sim, SceneConfig(bags_min=6, bags_max=8), 11)
h = hashlib.sha256()
for a in (obs.color, obs.height, obs.instances, *(c.depth for c in obs.cameras)):
    h.update(np.ascontiguousarray(a).tobytes())
print(h.hexdigest())
"""


def test_same_seed_same_arrays_also_in_another_process(sim, small_config):
    first, _ = render_scene(sim, small_config, 11)
    second, _ = render_scene(sim, small_config, 11)  # same client, after other work
    assert digest(first) == digest(second)
    other = subprocess.run([sys.executable, "-c", DIGEST_SCRIPT], capture_output=True,
                           text=True, check=True)
    assert other.stdout.strip() == digest(first)


def test_different_seed_different_scene(sim, small_config):
    a, _ = render_scene(sim, small_config, 1)
    b, _ = render_scene(sim, small_config, 2)
    assert digest(a) != digest(b)


def test_every_bag_settles_inside_the_tote(sim, small_config):
    scene = build_scene(sim, small_config, 3)
    units = sum(len(bag.plan.shape.compartment_bounds) for bag in scene.bags)  # a pack holds 2
    assert small_config.bags_min <= units <= small_config.bags_max
    assert escaped_bodies(sim, small_config, [b.body for b in scene.bags]) == []
    for bag in scene.bags:
        pos, _ = sim.client.getBasePositionAndOrientation(bag.body)
        assert abs(pos[0]) < 0.3 and abs(pos[1]) < 0.2 and 0 < pos[2] < 0.3


def test_escaped_bag_is_detected(sim, small_config):
    scene = build_scene(sim, small_config, 4)
    bag = scene.bags[0].body
    sim.client.resetBasePositionAndOrientation(bag, (0.6, 0.0, 0.1), (0, 0, 0, 1))
    assert escaped_bodies(sim, small_config, [b.body for b in scene.bags]) == [bag]


def test_failed_drops_are_resampled_and_counted(sim, small_config, monkeypatch):
    real = scene_module.escaped_bodies
    calls = []

    def first_drop_escapes(*args):
        calls.append(1)
        return [99] if len(calls) == 1 else real(*args)

    monkeypatch.setattr(scene_module, "escaped_bodies", first_drop_escapes)
    scene = build_scene(sim, small_config, 5)
    assert scene.attempt == 1 and scene.resamples == {"escaped": 1}


def test_a_scene_that_never_settles_is_an_error(sim):
    config = SceneConfig(bags_min=6, bags_max=6, settle_linear_speed=0.0, settle_max_steps=40,
                         max_resamples=1)
    with pytest.raises(SceneError, match="failed 2 drops"):
        build_scene(sim, config, 0)


def test_same_sku_share_sets_the_main_product():
    config = SceneConfig(bags_min=10, bags_max=10, same_sku_share=0.7)
    _, plans = sample_contents(config, np.random.default_rng(0))
    assert sum(p.product == 0 for p in plans) == 7
    _, plans = sample_contents(SceneConfig(bags_min=10, bags_max=10, same_sku_share=1.0),
                               np.random.default_rng(0))
    assert {p.product for p in plans} == {0}
    _, plans = sample_contents(SceneConfig(bags_min=10, bags_max=10, same_sku_share=0.0),
                               np.random.default_rng(0))
    assert sorted(p.product for p in plans) == list(range(10))


def test_a_scene_plan_needs_no_simulation_and_is_what_gets_built(sim, small_config):
    first = plan_scene(small_config, np.random.default_rng(np.random.SeedSequence([6, 0])))
    again = plan_scene(small_config, np.random.default_rng(np.random.SeedSequence([6, 0])))
    assert first.bags == again.bags and first.poses == again.poses
    scene = build_scene(sim, small_config, 6)
    assert scene.attempt == 0 and [bag.plan for bag in scene.bags] == first.bags


def test_layer_capacity_turns_bags_when_more_fit():
    config = SceneConfig()  # 0.60 x 0.40 m tote, 4 mm between packed bags
    assert layer_capacity(config, 0.30, 0.20) == (2, True)  # straight only one fits
    assert layer_capacity(config, 0.20, 0.13) == (6, False)  # 2 x 3 straight, 4 turned
    assert layer_capacity(config, 0.36, 0.26) == (2, True)


def test_whole_layer_count_takes_the_nearest_whole_layers():
    config = SceneConfig(bags_min=6, bags_max=20)
    assert whole_layer_count(config, 13, 4) == 12
    assert whole_layer_count(config, 14, 4) == 12  # a tie goes to the smaller
    assert whole_layer_count(config, 19, 4) == 20
    assert whole_layer_count(config, 7, 25) == 7  # no whole layer fits the bounds


@given(low=st.integers(1, 30), span=st.integers(0, 30), capacity=st.integers(1, 40),
       pick=st.floats(0, 1))
def test_whole_layer_count_stays_in_bounds(low, span, capacity, pick):
    config = SceneConfig(bags_min=low, bags_max=low + span)
    n = low + round(pick * span)
    count = whole_layer_count(config, n, capacity)
    fits = any(low <= k * capacity <= low + span for k in range(1, 80))
    assert low <= count <= low + span
    assert count % capacity == 0 if fits else count == n


def test_a_whole_layer_tote_starts_with_a_full_top_layer():
    config = SceneConfig(bags_min=6, bags_max=20, whole_layers=1.0)
    for seed in range(20):
        rng = np.random.default_rng(seed)
        products, plans = sample_contents(config, rng)
        capacity, _ = layer_capacity(config, products[0].length, products[0].width)
        if capacity > 20:
            continue
        assert len(plans) % capacity == 0
        poses = spawn_poses(config, plans, layout_slots(config, plans, rng))
        tops = sorted(round(p.z, 4) for p in poses)
        assert tops.count(tops[-1]) == capacity  # every bag of the last layer spawns on top


def test_ground_truth_agrees_with_the_segmentation_buffer(sim, small_config):
    observation, _ = render_scene(sim, small_config, 6)
    scene = build_scene(sim, small_config, 6)  # same seed: the same bodies and instances
    instance_of_body = scene.instance_of_body
    grid = TopDownGrid.from_config(small_config)
    seen_in_buffers = set()
    for camera, image in zip(camera_rig(small_config), observation.cameras, strict=True):
        bodies = body_of_segmentation(image.segmentation)
        points = back_project(image.depth.astype(np.float64), camera)
        rows, cols = grid.tote_to_pixel(points[..., 0], points[..., 1])
        on_grid = (rows >= 1) & (rows < grid.rows - 1) & (cols >= 1) & (cols < grid.cols - 1)
        for body, instance in instance_of_body.items():
            pixels = (bodies == body) & on_grid
            if pixels.sum() < 50:
                continue
            seen_in_buffers.add(instance)
            r, c = rows[pixels], cols[pixels]
            top = np.abs(observation.height[r, c] - points[..., 2][pixels]) < 0.003
            agree = observation.instances[r, c][top] == instance
            assert agree.mean() > 0.9, (instance, agree.mean())
    visible = set(np.unique(observation.instances)) - {0}
    assert seen_in_buffers <= visible


def _length_neighbours(slots):
    """Pairs of packed slots that touch end to end along their bags' length."""
    by_cell = {slot.cell: slot for slot in slots if slot.cell is not None}
    pairs = []
    for slot in by_cell.values():
        other = by_cell.get(next_along_length(slot.cell, slot.turned))
        if other is not None:
            pairs.append((slot, other))
    return pairs


@pytest.mark.parametrize("seed", range(8))
def test_joined_pairs_replace_two_end_to_end_bags_by_one_pack(seed):
    config = SceneConfig(joined_pair_share=1.0, whole_layers=0.0)
    rng = np.random.default_rng(seed)
    _, plans = sample_contents(config, rng)
    slots = layout_slots(config, plans, rng)
    joined_plans, joined_slots = join_pairs(config, plans, slots, rng)
    packs = [p for p in joined_plans if p.shape.compartments]
    assert len(joined_plans) == len(plans) - len(packs)
    assert sum(p.mass for p in joined_plans) == pytest.approx(sum(p.mass for p in plans))
    assert packs or not _length_neighbours(slots)  # with share 1 a neighbour is always taken
    centres = {(round(s.x, 6), round(s.y, 6)) for s in slots}
    for slot in joined_slots:
        shape = joined_plans[slot.bag].shape
        if not shape.compartments:
            continue
        # Each compartment's centre is where one of the two bags lay, `gap` apart.
        (a0, a1), (b0, b1) = shape.compartments
        assert a1 - a0 == pytest.approx(b1 - b0) == pytest.approx((shape.length - (b0 - a1)) / 2)
        for lo, hi in shape.compartments:
            c = (lo + hi) / 2
            xy = (round(slot.x + c * np.cos(slot.yaw), 6), round(slot.y + c * np.sin(slot.yaw), 6))
            assert xy in centres


def test_tote_scope_joins_every_free_pair_or_none():
    config = SceneConfig(joined_pair_share=0.5, joined_pair_scope="tote", whole_layers=0.0)
    two_pack_totes = 0
    for seed in range(12):
        rng = np.random.default_rng(seed)
        _, plans = sample_contents(config, rng)
        slots = layout_slots(config, plans, rng)
        joined_plans, joined_slots = join_pairs(config, plans, slots, rng)
        if not any(p.shape.compartments for p in joined_plans):
            continue
        two_pack_totes += 1
        # A two-pack tote: no two single main-product bags left touching end to end.
        singles = [s for s in joined_slots if s.cell is not None
                   and not joined_plans[s.bag].shape.compartments
                   and joined_plans[s.bag].product == 0]
        assert not _length_neighbours(singles)
    assert 0 < two_pack_totes < 12


def test_tote_scope_decides_once_per_tote():
    config = SceneConfig(joined_pair_share=0.5, joined_pair_scope="tote")
    with_packs = [any(b.shape.compartments for b in plan_scene(
        config, np.random.default_rng(seed)).bags) for seed in range(200)]
    assert 0.38 < np.mean(with_packs) < 0.62  # binomial(200, 0.5): 3 sigma is 0.106


def test_no_joined_pairs_without_the_knob():
    config = SceneConfig(joined_pair_share=0.0)
    for seed in range(10):
        plan = plan_scene(config, np.random.default_rng(seed))
        assert not any(bag.shape.compartments for bag in plan.bags)


def test_joined_pack_is_one_body_and_one_instance(sim):
    config = SceneConfig(joined_pair_share=1.0, bags_min=6, bags_max=6, whole_layers=0.0)
    scene = build_scene(sim, config, 3)
    packs = [bag for bag in scene.bags if bag.plan.shape.compartments]
    assert packs
    obs = Viewer.from_config(config).observe(scene, scene.noise_rng())
    seen = set(np.unique(obs.instances)) - {0}
    assert seen <= {bag.instance for bag in scene.bags}
    for bag in packs:
        assert sim.client.getNumJoints(bag.body) == 1  # two compartments, one hinge


def test_a_packs_pixels_go_to_its_two_compartments(sim):
    config = SceneConfig(joined_pair_share=1.0, bags_min=6, bags_max=6, whole_layers=0.0)
    scene = build_scene(sim, config, 3)
    viewer = Viewer.from_config(config)
    instances = viewer.observe(scene, scene.noise_rng()).instances
    labels, pack_of = compartment_labels(scene, instances, viewer.grid)
    packs = [bag for bag in scene.bags if bag.plan.shape.compartments
             and (instances == bag.instance).sum() > 500]
    assert packs and set(pack_of.values()) >= {bag.instance for bag in packs}
    assert np.array_equal(labels > 0, instances > 0)
    for label, instance in pack_of.items():
        first, second = (labels == instance).sum(), (labels == label).sum()
        assert 0.6 < first / second < 1.6  # two compartments of one size, both in view
        # They face each other across the seal, at most the film's gap apart.
        near = ndimage.binary_dilation(labels == instance, iterations=3)
        assert (near & (labels == label)).sum() >= 10
