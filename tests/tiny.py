"""Tiny synthetic totes: rectangles of colour and height, with their Mask R-CNN targets."""

import dataclasses

import numpy as np
import torch

from segmentation.latent import LatentConfig
from segmentation.latent_build import build_latent
from segmentation.maskrcnn import ModelConfig

TINY = ModelConfig(image_size=(64, 96), anchor_sizes=(8, 16, 32, 64))
TINY_FIELDS = {"image_size": (64, 96), "anchor_sizes": (8, 16, 32, 64), "latent_dim": 8}
TINY_LATENT = LatentConfig(**TINY_FIELDS)


def tiny_as(config_class, **fields):
    """A tiny model of another form: its config class's defaults, TINY_LATENT's sizes,
    and `fields`."""
    return config_class(**{**TINY_FIELDS, **fields})


def tiny_batch(n=4, seed=0):
    rng = np.random.default_rng(seed)
    images, targets = [], []
    for _ in range(n):
        masks, boxes = [], []
        image = torch.zeros(4, 64, 96)
        for _ in range(2):
            r0, c0 = int(rng.integers(0, 30)), int(rng.integers(0, 50))
            h, w = int(rng.integers(16, 30)), int(rng.integers(20, 40))
            m = torch.zeros(64, 96, dtype=torch.uint8)
            m[r0:r0 + h, c0:c0 + w] = 1
            image[:3, r0:r0 + h, c0:c0 + w] = torch.tensor(rng.uniform(0.2, 1.0, 3),
                                                          dtype=torch.float32)[:, None, None]
            image[3, r0:r0 + h, c0:c0 + w] = 0.03
            masks.append(m)
            boxes.append([c0, r0, c0 + w, r0 + h])
        images.append(image)
        targets.append({"boxes": torch.tensor(boxes, dtype=torch.float32),
                        "labels": torch.ones(len(boxes), dtype=torch.int64),
                        "masks": torch.stack(masks)})
    return images, targets


class TinyScenes:
    """A few tiny labelled scenes, as ToteDataset.load returns them."""

    def __init__(self, n, seed=3):
        self.images, self.targets = tiny_batch(n, seed=seed)

    def __len__(self):
        return len(self.images)

    def load(self, index):
        return self.images[index], self.targets[index]


def posteriors_with_a_truth_path(config, gain, n=1):
    """The posterior of `n` tiny scenes from one learned encoder, without and with a truth
    path of `gain`: `config` is a truth-path config (TruthConfig, SpatialConfig), the model
    without the path the same at gain 0 (or, for TruthConfig, the paper's of its fields).
    Returns (model with the path, images, targets as transformed, FPN features,
    (mu, logvar) without, (mu, logvar) with)."""
    from segmentation.latent_truth import TruthConfig

    if type(config) is TruthConfig:
        fields = dataclasses.asdict(config)
        del fields["encoder_truth_gain"], fields["encoder_truth_statistic"]
        without = LatentConfig(**fields)
    else:
        without = dataclasses.replace(config, encoder_truth_gain=0.0)
    torch.manual_seed(0)
    plain = build_latent(without)
    torch.manual_seed(0)
    carried = build_latent(dataclasses.replace(config, encoder_truth_gain=gain))
    carried.load_state_dict(plain.state_dict(), strict=False)  # the same learned encoder
    assert "encoder.truth.weight" not in plain.state_dict()  # gain 0: no path, old checkpoints
    images, targets = tiny_batch(n)
    batch, targets = plain.transform(images, targets)
    features = plain.backbone(batch.tensors)
    return (carried, images, targets, features,
            plain.encoder(features, targets, batch.image_sizes),
            carried.encoder(features, targets, batch.image_sizes))
