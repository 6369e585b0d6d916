"""experiments/code_scales.py: which checkpoints it reads, and the one line it ends with
on a name it does not know or a malformed NAME=FILE."""

import subprocess
import sys

import pytest
from experiment_script import load_script

from picksim.errors import UsageError
from picksim.provenance import ROOT

scales = load_script("code_scales")


def test_named_models_then_checkpoints_in_the_order_given():
    chosen = scales.targets(["latent-shared"], ["s1=runs/a.pt", "s2=runs/b.pt"])
    assert list(chosen) == ["latent-shared", "s1", "s2"]
    assert chosen["latent-shared"].name == "latent_shared.pt"
    assert chosen["s2"].as_posix() == "runs/b.pt"


@pytest.mark.parametrize("models, checkpoints, words", [
    (["maskrcnn"], [], "not a shipped latent model"),
    ([], ["runs/a.pt"], "write NAME=FILE"),
])
def test_a_bad_choice_is_a_usage_error(models, checkpoints, words):
    with pytest.raises(UsageError, match=words):
        scales.targets(models, checkpoints)


def test_the_script_ends_a_bad_name_in_one_line_and_exit_2():
    result = subprocess.run([sys.executable, "experiments/code_scales.py", "--models", "mrcnn"],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 2 and "mrcnn" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_a_prior_of_known_spread_gives_its_known_scales():
    import dataclasses
    import math

    import torch
    from tiny import TINY_LATENT, tiny_batch

    from segmentation.latent_build import build_latent

    config = dataclasses.replace(TINY_LATENT, injection="levels", prior="levels",
                                 encoder="attention", encoder_roi=16, encoder_node=32,
                                 attention_layers=2)
    torch.manual_seed(0)
    model = build_latent(config)
    d, levels = config.latent_dim, len(model.prior.stacks)
    with torch.no_grad():  # every level's last conv outputs its bias alone: mu 0, sigma 2
        for stack in model.prior.stacks:
            stack[-1].weight.zero_()
            stack[-1].bias[:d] = 0.0
            stack[-1].bias[d:] = 2 * math.log(2.0) / levels

    class Scenes:
        images, targets = tiny_batch(n=2)

        def __len__(self):
            return 2

        def load(self, index):
            return self.images[index], self.targets[index]

    found = scales.scales(model, Scenes(), images=5)
    assert found["sigma_p"] == pytest.approx(2.0, rel=1e-5)
    assert found["mu_p_norm"] == pytest.approx(0.0, abs=1e-6)
    assert found["draw_noise"] == pytest.approx(2.0 * math.sqrt(d), rel=1e-5)
    assert 0 < found["sigma_q"] and found["kl"] > 0
    assert not model.training
