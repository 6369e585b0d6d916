"""The grasp policy's training: the masked loss, the labels' round trip through the shards'
bits, the validation metric on a net that knows the answers, a resumed training that
equals one run, and one real rollout's shard."""

import numpy as np
import pytest
import torch
from release.train_grasp_policy import _collect, _init, batch, masked_bce, regret, train

from picksim.bench.grasp_labels import cup_labels

SHAPE = (12, 9, 8, 12)  # yaws, cups, coarse rows and cols of a 16 x 24 image


def steps_of(n=6, seed=0):
    rng = np.random.default_rng(seed)
    labels = rng.random((n, *SHAPE)) < 0.3
    return {"color": rng.integers(0, 255, (n, 16, 24, 3), dtype=np.uint8),
            "height": rng.random((n, 16, 24)).astype(np.float16) * 0.1,
            "labels": np.stack([np.packbits(x) for x in labels]),
            "episode": np.repeat(np.arange(n // 2), 2),
            "plates": torch.ones(SHAPE[0], *SHAPE[2:], dtype=torch.bool)}, labels


def test_the_loss_counts_only_placements_whose_plate_fits():
    logits = torch.zeros(1, 2, 1, 1, 2)
    labels = torch.tensor([1.0, 0.0, 1.0, 1.0]).view(1, 2, 1, 1, 2)
    plates = torch.tensor([[[True, False]], [[False, False]]])
    assert float(masked_bce(logits, labels, plates)) == pytest.approx(np.log(2))
    logits[0, 0, 0, 0, 0] = 50.0  # the one counted cup now right: no loss
    assert float(masked_bce(logits, labels, plates)) == pytest.approx(0.0, abs=1e-6)


def test_labels_come_back_from_the_shards_bits():
    steps, labels = steps_of()
    images, unpacked = batch(steps, np.array([3, 1]), SHAPE)
    assert images.shape == (2, 4, 16, 24)
    assert torch.equal(unpacked.bool(), torch.from_numpy(labels[[3, 1]]))


class Oracle(torch.nn.Module):
    """A 'net' whose logits are the labels of the images it is shown, in order."""

    def __init__(self, labels, order):
        super().__init__()
        self.queue = [torch.from_numpy(labels[i]).float() * 20 - 10 for i in order]

    def forward(self, images):
        return torch.stack([self.queue.pop(0) for _ in range(len(images))])


def test_a_net_that_knows_the_labels_has_no_regret():
    steps, labels = steps_of()
    index = np.arange(6)
    metrics = regret(Oracle(labels, index), steps, index, SHAPE)
    assert metrics["choice_share"] == pytest.approx(1.0)
    assert metrics["cups_opened_off_label"] == 0.0
    assert metrics["cups_at_choice"] == metrics["cups_best"]
    wrong = regret(Oracle(~labels, index), steps, index, SHAPE)
    assert wrong["cups_opened_off_label"] > 0 and wrong["choice_share"] < 1.0


def test_a_resumed_training_is_the_training_in_one_go(tmp_path, monkeypatch):
    monkeypatch.setattr("release.train_grasp_policy.CHECKPOINT_EVERY", 2)
    steps, _ = steps_of()
    once = train(steps, tmp_path / "once", 3, 4, 2, 1e-3, seed=5)
    train(steps, tmp_path / "split", 3, 2, 2, 1e-3, seed=5)
    resumed = train(steps, tmp_path / "split", 3, 4, 2, 1e-3, seed=5)
    for a, b in zip(once["net"].state_dict().values(), resumed["net"].state_dict().values(),
                    strict=True):
        assert torch.equal(a, b)
    assert resumed["state"]["step"] == 4 and len(resumed["state"]["history"]) == 2


@pytest.mark.slow
def test_a_rollout_shard_holds_the_observations_and_their_labels(tmp_path):
    _init(101, tmp_path)
    steps = _collect(0)
    with np.load(tmp_path / "episode_00000.npz") as shard:
        assert len(shard["color"]) == steps >= 1
        assert shard["color"].shape[1:] == (160, 240, 3)
        labels = np.unpackbits(shard["labels"][0], count=int(np.prod((12, 9, 80, 120))))
        tote_seed = int(shard["tote_seed"])
    from release.train_grasp_policy import _worker
    env = _worker["env"]
    env.reset(seed=tote_seed)
    truth = env.observation
    expected = cup_labels(truth.instances, truth.height, truth.grid)
    assert np.array_equal(labels.reshape(expected.shape), expected)


def test_the_learning_rate_holds_then_falls_to_nothing():
    from release.train_grasp_policy import lr_share

    assert [lr_share(s, 8) for s in (0, 5, 6, 7, 8)] == [1.0, 1.0, 1.0, 0.5, 0.0]
    # a run extended from 3000 to 4000 steps had the longer run's rate all along
    assert all(lr_share(s, 3000) == lr_share(s, 4000) == 1.0 for s in range(0, 2250, 50))


def test_the_zoo_file_of_the_policy_is_the_schedule_its_card_was_made_with():
    import json

    from release.train_grasp_policy import RECIPE, read_recipe

    from picksim_assets import WEIGHTS_DIR

    recipe = read_recipe(RECIPE)
    card = json.loads((WEIGHTS_DIR / "grasp_fcn.json").read_text())
    assert recipe.model == card["model_config"]
    assert (recipe.episodes, recipe.seed) == (card["data_set"]["episodes"],
                                              card["data_set"]["seed"])
    assert (recipe.iters, recipe.batch, recipe.lr) == (card["iterations"], card["batch"],
                                                       card["lr"])


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.update(kind="latent"), "kind 'latent' is not grasp_fcn"),
    (lambda d: d["stages"].append(d["stages"][0]), "not a grasp recipe"),
    (lambda d: d.pop("rollouts"), "not a grasp recipe"),
    (lambda d: d["model"].update(depth=3), "model takes yaws, cups and width"),
])
def test_a_bad_grasp_recipe_is_refused_naming_the_problem(tmp_path, change, message):
    import json

    from release.train_grasp_policy import RECIPE, read_recipe

    from picksim.errors import UsageError

    doc = json.loads(RECIPE.read_text())
    change(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(UsageError, match=message):
        read_recipe(path)
