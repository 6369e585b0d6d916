"""A Latent-MaskRCNN from its config: MaskRCNN's parts, then a prior, an encoder and an
injection, each form's own, chosen by the config's class.

The paper's model is `LatentConfig` (segmentation.latent), in three forms by its
injection: "reference" (its public implementation's parts, segmentation.latent_reference),
"shared" (that injection as one quietly started conv shared by the levels) and "text" (its
words). A control and the extensions each have a config class and a builder of their own:
"coords" (segmentation.latent_coords), "truth" (segmentation.latent_truth), "placed"
(segmentation.latent_placed), "spatial" (segmentation.latent_spatial). The parts are made
in the order the checkpoints were trained in (MaskRCNN's, then prior, encoder, injection),
so a seeded build gives the starting weights it always gave.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from torch import nn

from segmentation.latent import (
    PAPER_FORMS,
    BiasInjection,
    ConvInjection,
    LatentConfig,
    LatentEncoder,
    LatentMaskRCNN,
    LatentPrior,
)
from segmentation.latent_coords import CoordsConfig, check_coords, coords_parts
from segmentation.latent_placed import PlacedConfig, check_placed, placed_parts
from segmentation.latent_reference import AttentionEncoder, LevelInjection, LevelPrior
from segmentation.latent_spatial import SpatialConfig, check_spatial, spatial_parts
from segmentation.latent_truth import TruthConfig, check_truth, truth_parts
from segmentation.maskrcnn import maskrcnn_parts

Parts = tuple[nn.Module, nn.Module, nn.Module]
# The reference implementation's parts: each needs the others (docs/LATENT.md).
REFERENCE = {"injection": "levels", "prior": "levels", "encoder": "attention"}
# The priors a prior-fitting stage may swap in (segmentation.recipes).
PRIORS = ("pooled", "placed", "levels")
# Each form's config class (the paper's three share one).
CONFIGS: dict[str, type[LatentConfig]] = {
    **dict.fromkeys(PAPER_FORMS.values(), LatentConfig), "coords": CoordsConfig,
    "truth": TruthConfig, "placed": PlacedConfig, "spatial": SpatialConfig}


def check_paper(config: LatentConfig) -> None:
    """The paper's parts: its injections, its text's or its reference's prior and encoder,
    the reference's three together."""
    for name, allowed in (("injection", PAPER_FORMS), ("prior", ("pooled", "levels")),
                          ("encoder", ("graph", "attention"))):
        if getattr(config, name) not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}, got "
                             f"{getattr(config, name)!r}")
    reference = [getattr(config, k) == v for k, v in REFERENCE.items()]
    if any(reference) and not all(reference):
        raise ValueError("the reference's parts come together: injection 'levels', prior "
                         "'levels' and encoder 'attention'")


def paper_parts(config: LatentConfig) -> Parts:
    """(prior, encoder, injection) of the paper's model, made in that order."""
    c, levels = config.fpn_channels, config.body_layers + 1
    if config.injection == "levels":
        return (LevelPrior(c, levels, config), AttentionEncoder(c, config),
                LevelInjection(c, levels, config))
    injection = {"convs": ConvInjection, "bias": BiasInjection}[config.injection]
    return LatentPrior(c, levels, config), LatentEncoder(c, config), injection(c, config)


# Each config class's rules and builder.
FORMS: dict[type[LatentConfig], tuple[Callable[[Any], None], Callable[[Any], Parts]]] = {
    LatentConfig: (check_paper, paper_parts), CoordsConfig: (check_coords, coords_parts),
    TruthConfig: (check_truth, truth_parts), PlacedConfig: (check_placed, placed_parts),
    SpatialConfig: (check_spatial, spatial_parts)}


def check_config(config: LatentConfig) -> None:
    """Every rule of the config's form; ValueError names the first one broken."""
    if type(config) not in FORMS:
        raise ValueError(f"no latent form has the config {type(config).__name__}")
    if config.injection_tiled_z_std is not None and config.injection_tiled_z_std < 0:
        raise ValueError(f"injection_tiled_z_std must be >= 0, got "
                         f"{config.injection_tiled_z_std}")
    FORMS[type(config)][0](config)


def latent_parts(config: LatentConfig) -> Parts:
    """(prior, encoder, injection) of a checked config, made in that order."""
    return FORMS[type(config)][1](config)


def build_latent(config: LatentConfig | None = None) -> LatentMaskRCNN:
    """The model of `config` (default: `LatentConfig()`, the paper's text form), newly
    initialised."""
    config = config or LatentConfig()
    check_config(config)
    parts = maskrcnn_parts(config)  # first: the order the shipped models were made in
    prior, encoder, injection = latent_parts(config)
    return LatentMaskRCNN(prior, encoder, injection, config.latent_dim, **parts)


def form_of(config: LatentConfig) -> str:
    """Which latent model a config builds (the registry checks a checkpoint against the
    name it is run under by this)."""
    return config.form


def latent_config(fields: dict[str, Any], form: str | None = None) -> LatentConfig:
    """The config of `form` with `fields`, checked: a recipe's model (form None: the
    paper's, its form by the injection) or a checkpoint's stored config. ValueError
    names a form or field that does not fit."""
    if form is not None and form not in CONFIGS:
        raise ValueError(f"form must be one of {', '.join(CONFIGS)}, got {form!r}")
    config_class = CONFIGS[form] if form else LatentConfig
    names = {f.name for f in dataclasses.fields(config_class)}
    if set(fields) - names:
        raise ValueError(f"{sorted(set(fields) - names)} are not fields of the "
                         f"{form or 'paper'}'s config {config_class.__name__}")
    config = config_class(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in fields.items()})
    if form is not None and config.form != form:
        raise ValueError(f"its fields build the {config.form} form, not {form}")
    check_config(config)
    return config


# What a checkpoint written before forms were stored holds for the fields that chose its
# form then (one config held them all): the values at which they were off.
UNFORMED_OFF = {"layout": "global", "place_channels": 8, "place_start": "random",
                "encoder_truth_gain": 0.0, "encoder_truth_statistic": "meeting"}


def unformed_config(fields: dict[str, Any]) -> LatentConfig:
    """The config of a checkpoint written before forms were stored: its form by the rule
    that held then (a spatial layout, else a placed part, else a truth path, else the
    injection), and its fields less those the form's config has no place for, each of
    which must be at its off value."""
    fields = {**UNFORMED_OFF, **fields}
    if fields["layout"] == "spatial":
        form = "spatial"
    elif "placed" in (fields.get("injection"), fields.get("prior")):
        form = "placed"
    elif fields["encoder_truth_gain"] > 0:
        form = "truth"
    elif fields.get("injection") == "bias-coords":
        form = "coords"
    else:
        form = None
    names = {f.name for f in dataclasses.fields(CONFIGS[form] if form else LatentConfig)}
    dropped = {k: fields.pop(k) for k in list(fields) if k not in names and k in UNFORMED_OFF}
    dropped.pop("layout")
    live = {k: v for k, v in dropped.items() if v != UNFORMED_OFF[k]}
    if live:
        raise ValueError(f"it sets {sorted(live)}, which its {form or 'paper'} form has "
                         "no place for")
    return latent_config(fields, form)
