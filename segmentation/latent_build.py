"""A Latent-MaskRCNN from its config: MaskRCNN's parts, then a prior, an encoder and an
injection, the paper's or an extension's, each chosen and checked here once.

The paper's model is `prior="pooled"`, `encoder_truth_gain=0`, `layout="global"` with the
injection "bias" (its public implementation's 1 x 1 conv over [features, z]) or "convs"
(its text's "a few convolutional layers"). A control: "bias-coords", the reference's
injection with two coordinate channels (`segmentation.latent_coords`). Extensions: the
placed injection and prior
(`segmentation.latent_placed`), the truth path (`segmentation.latent_truth`), a spatial z
(`segmentation.latent_spatial`). The parts are made in the order the checkpoints were
trained in (MaskRCNN's, then prior, encoder, injection), so a seeded build gives the same
starting weights as before the parts were split apart.
"""

from __future__ import annotations

from torch import nn

from segmentation.latent import (
    BiasInjection,
    ConvInjection,
    LatentConfig,
    LatentEncoder,
    LatentMaskRCNN,
    LatentPrior,
)
from segmentation.latent_coords import CoordInjection
from segmentation.latent_placed import PlacedInjection, PlacedPrior
from segmentation.latent_reference import AttentionEncoder, LevelInjection, LevelPrior
from segmentation.latent_spatial import SpatialEncoder, SpatialPrior
from segmentation.latent_truth import TRUTH_STATISTICS, TruthPathEncoder
from segmentation.maskrcnn import maskrcnn_parts

INJECTIONS = {"convs": ConvInjection, "bias": BiasInjection, "placed": PlacedInjection,
              "bias-coords": CoordInjection, "levels": LevelInjection}
LAYOUTS = ("global", "spatial")
PRIORS = ("pooled", "placed", "levels")
ENCODERS = ("graph", "attention")
# The reference implementation's parts: each needs the others (docs/LATENT.md).
REFERENCE = {"injection": "levels", "prior": "levels", "encoder": "attention"}


def _choice(name: str, value: str, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")


def check_config(config: LatentConfig) -> None:
    """Every rule of how the paper's parts and the extensions combine; ValueError names
    the first one broken."""
    _choice("injection", config.injection, INJECTIONS)
    _choice("layout", config.layout, LAYOUTS)
    _choice("prior", config.prior, PRIORS)
    _choice("encoder", config.encoder, ENCODERS)
    reference = {k: getattr(config, k) == v for k, v in REFERENCE.items()}
    if any(reference.values()) and not all(reference.values()):
        raise ValueError("the reference's parts come together: injection 'levels', prior "
                         "'levels' and encoder 'attention'")
    if all(reference.values()) and (config.layout != "global" or config.encoder_truth_gain):
        raise ValueError("the reference form has one global z and no truth path")
    _choice("encoder_truth_statistic", config.encoder_truth_statistic, TRUTH_STATISTICS)
    if config.injection_tiled_z_std is not None and config.injection_tiled_z_std < 0:
        raise ValueError(f"injection_tiled_z_std must be >= 0, got "
                         f"{config.injection_tiled_z_std}")
    if config.place_channels < 1:
        raise ValueError(f"place_channels must be at least 1, got {config.place_channels}")
    if config.encoder_truth_gain < 0:
        raise ValueError(f"encoder_truth_gain must be >= 0, got {config.encoder_truth_gain}")
    if config.layout == "spatial":
        _check_spatial(config)


def _check_spatial(config: LatentConfig) -> None:
    """A spatial z is a map read by the convs injection, with a prior per cell."""
    if config.injection != "convs":
        raise ValueError("a spatial z needs the convs injection (a bias is one shift "
                         "everywhere; placing is for a global z)")
    if config.encoder_truth_statistic != "meeting":
        raise ValueError("a spatial truth path reads each cell's meeting map; the area "
                         "and grid statistics are one code per image (global layout)")
    if config.prior != "pooled":
        raise ValueError("a spatial z has a prior per cell already; a placed prior is for "
                         "a global z")


def latent_parts(config: LatentConfig) -> tuple[nn.Module, nn.Module, nn.Module]:
    """(prior, encoder, injection) of a checked config, made in that order."""
    c, levels = config.fpn_channels, config.body_layers + 1
    if config.injection == "levels":
        return (LevelPrior(c, levels, config), AttentionEncoder(c, config),
                LevelInjection(c, levels, config))
    if config.layout == "spatial":
        prior, encoder = SpatialPrior(c, config), SpatialEncoder(c, config)
    else:
        prior = (PlacedPrior(c, config) if config.prior == "placed"
                 else LatentPrior(c, levels, config))
        if config.encoder_truth_gain > 0:
            encoder = TruthPathEncoder(c, config)
        else:
            encoder = LatentEncoder(c, config)
    return prior, encoder, INJECTIONS[config.injection](c, config)


def build_latent(config: LatentConfig | None = None) -> LatentMaskRCNN:
    """The model of `config` (default: the paper's, `LatentConfig()`), newly initialised."""
    config = config or LatentConfig()
    check_config(config)
    parts = maskrcnn_parts(config)  # first: the order the shipped models were made in
    prior, encoder, injection = latent_parts(config)
    return LatentMaskRCNN(prior, encoder, injection, config.latent_dim, **parts)


FORMS = {"levels": "reference", "bias": "shared", "convs": "text", "bias-coords": "coords"}


def form_of(config: LatentConfig) -> str:
    """Which latent model a config builds: "reference" (the authors' implementation),
    "shared" (one shared, quietly started 1 x 1 conv: the control today's `latent` is),
    "text" (the paper's words), the control "coords", or an extension ("placed",
    "spatial", "truth"). The registry checks that a checkpoint is the model its name
    promises by this."""
    if config.layout == "spatial":
        return "spatial"
    if config.injection == "placed" or config.prior == "placed":
        return "placed"
    if config.encoder_truth_gain > 0:
        return "truth"
    return FORMS[config.injection]
