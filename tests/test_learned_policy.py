"""The learned grasp policy: the net's shapes, the choice of placement and cups from its
scores, the depth rule, the skip after a miss, and clear errors for bad weights. The
policy reads only the colour and height arrays: the env it is handed here has no masks."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from picksim.bench.grasp_labels import STRIDE, coarse_shape, plate_masks
from picksim.bench.grasp_net import GraspQualityNet, image_tensor
from picksim.bench.learned_policy import LearnedGraspPolicy, depth_trim, load_net, surface
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.sim.fusion import TopDownGrid

CONFIG = SceneConfig()
GRID = TopDownGrid.from_config(CONFIG)
ENV = SimpleNamespace(config=CONFIG)  # no observation, no scene: nothing to read masks from


def weights(tmp_path, width=8):
    path = tmp_path / "net.pt"
    net = GraspQualityNet(width=width)
    torch.save({"model": net.state_dict(), "config": {"yaws": 12, "cups": 9, "width": width}},
               path)
    return path


def arrays():
    return {"color": np.zeros((GRID.rows, GRID.cols, 3), np.uint8),
            "height": np.full((GRID.rows, GRID.cols), 0.03, np.float32)}


def observation():
    """What the policy reads of an observation: colour, height and the grid, no masks."""
    return SimpleNamespace(**arrays(), grid=GRID)


def test_the_net_scores_every_placement_on_the_coarse_grid():
    net = GraspQualityNet(width=8).eval()
    image = image_tensor(arrays()["color"], arrays()["height"])
    assert image.shape == (4, GRID.rows, GRID.cols) and float(image[3].max()) == pytest.approx(0.1)
    with torch.no_grad():
        assert net(image[None]).shape == (1, 12, 9, *coarse_shape(GRID))
        assert net(torch.zeros(2, 4, 7, 9)).shape == (2, 12, 9, 4, 5)


def test_the_policy_takes_the_placement_with_most_expected_cups(tmp_path, monkeypatch):
    policy = LearnedGraspPolicy(weights(tmp_path), threads=1)
    probs = np.full((12, 9, *coarse_shape(GRID)), 0.05, np.float32)
    probs[3, :, 40, 60] = 0.9  # nine cups likely at yaw 3, placement (40, 60)
    probs[3, 4, 40, 60] = 0.2  # but not the middle one
    probs[0, :, 30, 50] = 0.75  # a close second (6.75 cups against 7.2 of those that open)
    monkeypatch.setattr(policy, "scores", lambda color, height: probs)
    grasp = policy.act(observation(), (), ENV).grasp
    x, y = GRID.pixel_to_tote(np.array(40 * STRIDE), np.array(60 * STRIDE))
    assert [grasp.x, grasp.y, grasp.yaw] == pytest.approx([float(x), float(y), 3 * np.pi / 24])
    assert grasp.cups == (True,) * 4 + (False,) + (True,) * 4
    # after that grasp misses, placements within a cup pitch of it are skipped
    again = policy.act(observation(), ((grasp.x, grasp.y),), ENV).grasp
    x2, y2 = GRID.pixel_to_tote(np.array(30 * STRIDE), np.array(50 * STRIDE))
    assert [again.x, again.y] == pytest.approx([float(x2), float(y2)])


def test_the_policy_refuses_where_no_placement_expects_a_cup(tmp_path, monkeypatch):
    policy = LearnedGraspPolicy(weights(tmp_path), threads=1)
    monkeypatch.setattr(policy, "scores", lambda color, height: np.full(
        (12, 9, *coarse_shape(GRID)), 0.1, np.float32))
    assert policy.act(observation(), (), ENV).grasp is None
    unsure = np.full((12, 9, *coarse_shape(GRID)), 0.3, np.float32)  # 2.7 cups, none > 0.5
    monkeypatch.setattr(policy, "scores", lambda color, height: unsure)
    assert policy.plan(arrays()["color"], arrays()["height"], GRID) is None
    assert policy.act(observation(), (), ENV).grasp is None


def test_a_real_forward_pass_gives_an_action_with_the_plate_inside(tmp_path):
    policy = LearnedGraspPolicy(weights(tmp_path), threads=1)
    torch.manual_seed(0)
    probs = policy.scores(arrays()["color"], arrays()["height"])
    assert probs.sum(axis=1).max() >= 1.0  # an untrained net's cups are near one half
    grasp = policy.act(observation(), (), ENV).grasp
    assert len(grasp.cups) == 9 and any(grasp.cups)
    row, col = GRID.tote_to_pixel(grasp.x, grasp.y)
    k = int(round(grasp.yaw / (np.pi / 24)))
    assert plate_masks(GRID)[k, int(row) // STRIDE, int(col) // STRIDE]


def test_the_choice_counts_the_cups_left_after_the_depth_rule(tmp_path, monkeypatch):
    """The placement of most expected cups straddles a 40 mm step, where the depth rule
    leaves 3 of its 9 cups; the runner-up lies flat and keeps all 9: the policy takes it
    (a lone cup under 2.4's creases mostly leaks: docs/ENV.md, "A learned grasp policy")."""
    policy = LearnedGraspPolicy(weights(tmp_path), threads=1)
    height = np.full((GRID.rows, GRID.cols), 0.05, np.float32)
    height[:, :120] = 0.01
    probs = np.full((12, 9, *coarse_shape(GRID)), 0.05, np.float32)
    probs[0, :, 40, 56] = 0.9  # across the step: cups 0-5 over the low side
    probs[0, :, 40, 75] = 0.8  # on the high side
    monkeypatch.setattr(policy, "scores", lambda color, height: probs)
    straddling = depth_trim(surface(height), 80, 112, 0.0, np.ones(9, bool), GRID, 0.018)
    assert straddling.tolist() == [False] * 6 + [True] * 3
    grasp = policy.plan(arrays()["color"], height, GRID)
    x, y = GRID.pixel_to_tote(np.array(80), np.array(150))
    assert (grasp.x, grasp.y) == pytest.approx((float(x), float(y)))
    assert all(grasp.cups)


def test_depth_trim_closes_cups_over_a_deep_step():
    height = np.full((GRID.rows, GRID.cols), 0.05, np.float32)
    height[:, :120] = 0.01  # the left half 40 mm lower
    cups = np.ones(9, bool)
    kept = depth_trim(surface(height), 80, 130, 0.0, cups, GRID, 0.018)
    # yaw 0: cups 0-2 sit one pitch (16 px) to the left of col 130, over the low half
    assert kept.tolist() == [False] * 3 + [True] * 6
    assert depth_trim(surface(np.full_like(height, 0.05)), 80, 130, 0.0, cups, GRID, 0.018).all()


def test_missing_or_torn_weights_are_usage_errors(tmp_path):
    with pytest.raises(UsageError, match="not found"):
        load_net(tmp_path / "nope.pt")
    torn = tmp_path / "torn.pt"
    torn.write_bytes(b"not a checkpoint")
    with pytest.raises(UsageError, match="unreadable"):
        load_net(torn)


def test_picksim_run_records_the_learned_policy_without_masks(tmp_path, small_config):
    import json

    from picksim.bench.harness import run
    from picksim.bench.runspec import RunSpec

    spec = RunSpec(model="grasp-fcn", grasps=6, seed=2)
    run(spec, tmp_path, workers=1, scene_config=small_config, progress=False)
    lines = (tmp_path / "records.jsonl").read_text().splitlines()
    recorded = [json.loads(line) for line in lines]
    assert len(recorded) >= 6 and all(
        r["truth"] == {} and (r["grasp"] is None or r["grasp"]["mask"] == -1) for r in recorded)
    from picksim.bench.replay import replay

    with pytest.raises(UsageError, match="plans without masks"):
        replay(tmp_path, 0)


def test_erosion_is_refused_for_a_policy_without_masks():
    from picksim.bench.runspec import RunSpec

    with pytest.raises(UsageError, match="--erode applies to masks"):
        RunSpec(model="grasp-fcn", erode=2).validate()


@pytest.mark.slow
def test_learned_records_do_not_depend_on_the_worker_count(small_config):
    from picksim.bench.harness import play
    from picksim.bench.policy import Rules

    def timeless(episodes):
        return [{k: v for k, v in r.items() if k != "timings"} for tote in episodes
                for r in tote]

    one = timeless(play(LearnedGraspPolicy, 10, Rules(seed=4), scene=small_config))
    two = timeless(play(LearnedGraspPolicy, 10, Rules(seed=4), scene=small_config, workers=2))
    assert one == two and len(one) >= 10


@pytest.mark.slow
def test_the_examples_entry_runs(monkeypatch, capsys):
    import sys

    from examples import learned_grasps

    monkeypatch.setattr(sys, "argv", ["learned_grasps", "--steps", "1", "--workers", "1"])
    learned_grasps.main()
    out = capsys.readouterr().out
    assert out.startswith("learned: ") and "maskrcnn + planner: " in out
