"""One recipe per model: a named, versioned description of a model's architecture and the
stages it is trained in, so that `picksim train --model NAME --data DIR` makes the model
its shipped file was made as, and a variant is a recipe file, not a row of flags.

A recipe is JSON (the shipped ones in assets/recipes/NAME.json):

    {"name": "latent-placed", "version": 1, "kind": "latent", "description": "...",
     "model": {LatentConfig fields that differ from the defaults},
     "init": "assets/weights/maskrcnn.pt" (assets/... names a shipped file) or null,
     "weights": "latent_placed.pt", "summary": "...", "form": "placed",
     "sample_rule": "text", "evaluates": false,   (a shipped model's: segmentation.zoo)
     "stages": [{"name": "decoder", "iters": 600, ...TrainConfig fields},
                {"name": "prior", "prior_only": true, "prior": "placed", ...}]}

Each stage is a `segmentation.train.TrainConfig` (its fields by name); a stage may also
swap in a new prior of another kind (`prior`, with `prior_only`). The first stage starts
from `init`, each later one from the stage before.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from picksim_assets import RECIPES_DIR
from segmentation.zoo import ZOO_KEYS, check_zoo_fields

KINDS = ("maskrcnn", "latent")
# What a recipe stage may set: the training schedule. Threads and seed are the run's.
STAGE_FIELDS = ("iters", "batch", "lr", "weight_decay", "optimiser", "momentum", "warmup",
                "keep_every", "kl_weight", "kl_start", "kl_ramp", "posterior_share",
                "prior_kl_weight", "prior_only", "val_every")


class RecipeError(ValueError):
    """A recipe that cannot be used, with a one-line reason naming it."""


@dataclass(frozen=True)
class Stage:
    name: str
    train: dict[str, Any]  # TrainConfig fields of this stage
    prior: str | None = None  # with prior_only: swap in a new prior of this kind

    def config(self, **run: Any):
        """The stage's TrainConfig, with the run's own settings (threads, seed, overrides)."""
        from segmentation.train import TrainConfig

        return TrainConfig(**{**self.train, **run})


@dataclass(frozen=True)
class Recipe:
    name: str
    version: int
    kind: str
    description: str
    model: dict[str, Any] = field(default_factory=dict)
    init: str | None = None
    stages: tuple[Stage, ...] = ()
    form: str | None = None  # latent: the model's form (None: the paper's, by its injection)

    def model_config(self):
        """The ModelConfig (maskrcnn) or the form's LatentConfig (latent) of the recipe's
        model."""
        if self.kind == "latent":
            from segmentation.latent_build import latent_config

            return latent_config(self.model, self.form)
        return config_class(self.kind)(**{k: tuple(v) if isinstance(v, list) else v
                                          for k, v in self.model.items()})


    def final_model_config(self):
        """The config of the model the last stage leaves: the first stage's, with the prior
        a later stage swapped in."""
        config = self.model_config()
        for stage in self.stages:
            config = fitted_config(config, stage.prior)
        return config


def config_class(kind: str) -> type:
    """Imported when a recipe is read, not when the command line lists the names."""
    from segmentation.latent import LatentConfig
    from segmentation.maskrcnn import ModelConfig

    return {"maskrcnn": ModelConfig, "latent": LatentConfig}[kind]


def fitted_config(config: Any, prior: str | None) -> Any:
    """The LatentConfig of a checkpoint a prior stage fits, with `prior` swapped in (the
    placed prior makes it a PlacedConfig); None keeps it."""
    from segmentation.latent_build import check_config
    from segmentation.latent_placed import with_placed_prior
    from segmentation.latent_spatial import SpatialConfig

    if prior is None:
        return config
    if isinstance(config, SpatialConfig):
        raise RecipeError(f"a {prior} prior replaces a global code's prior; the model it "
                          "fits is spatial")
    fitted = (with_placed_prior(config) if prior == "placed"
              else dataclasses.replace(config, prior=prior))
    check_config(fitted)
    return fitted


def _fail(where: str, message: str) -> RecipeError:
    return RecipeError(f"recipe {where}: {message}")


def parse_recipe(doc: Any, where: str) -> Recipe:
    """A recipe from its JSON document, every field checked; RecipeError names the first
    bad one."""
    if not isinstance(doc, dict):
        raise _fail(where, "must be a JSON object")
    unknown = set(doc) - {"name", "version", "kind", "description", "model", "init",
                          "stages", *ZOO_KEYS}
    if unknown:
        raise _fail(where, f"unknown keys {sorted(unknown)}")
    try:
        check_zoo_fields(doc, where)
    except ValueError as exc:
        raise RecipeError(str(exc)) from None
    kind = doc.get("kind")
    if kind not in KINDS:
        raise _fail(where, f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if not isinstance(doc.get("name"), str) or not isinstance(doc.get("version"), int):
        raise _fail(where, "needs a name (text) and a version (a whole number)")
    model = doc.get("model", {})
    if not isinstance(model, dict):
        raise _fail(where, f"model must be an object of config fields, got {model!r}")
    if kind == "maskrcnn":
        names = {f.name for f in dataclasses.fields(config_class(kind))}
        if set(model) - names:
            raise _fail(where, f"model fields must be ModelConfig fields; unknown: "
                               f"{sorted(set(model) - names)}")
    init = doc.get("init")
    if init is not None and not isinstance(init, str):
        raise _fail(where, "init must be a checkpoint path or null")
    stages_doc = doc.get("stages")
    if not isinstance(stages_doc, list) or not stages_doc:
        raise _fail(where, "needs a list of stages")
    stages = tuple(_stage(s, kind, f"{where}, stage {i + 1}") for i, s in enumerate(stages_doc))
    if len({s.name for s in stages}) != len(stages):
        raise _fail(where, "stage names must differ")
    recipe = Recipe(doc["name"], doc["version"], kind, str(doc.get("description", "")),
                    model, init, stages, doc.get("form"))
    try:
        recipe.final_model_config()
    except (TypeError, ValueError) as exc:
        raise _fail(where, f"its model does not fit: {exc}") from None
    return recipe


def _stage(doc: Any, kind: str, where: str) -> Stage:
    if not isinstance(doc, dict) or not isinstance(doc.get("name"), str):
        raise RecipeError(f"recipe {where}: a stage is an object with a name")
    train = {k: v for k, v in doc.items() if k not in ("name", "prior")}
    unknown = set(train) - set(STAGE_FIELDS)
    if unknown:
        raise RecipeError(f"recipe {where}: unknown stage fields {sorted(unknown)} (a stage "
                          f"sets {', '.join(STAGE_FIELDS)}, name and prior)")
    from segmentation.latent_build import PRIORS

    prior = doc.get("prior")
    if prior is not None and (kind != "latent" or not train.get("prior_only")
                              or prior not in PRIORS):
        raise RecipeError(f"recipe {where}: prior swaps a latent model's prior in a prior-only "
                          f"stage: one of {', '.join(PRIORS)}")
    if kind != "latent" and train.get("prior_only"):
        raise RecipeError(f"recipe {where}: prior_only is for a latent model")
    stage = Stage(doc["name"], train, prior)
    try:
        check_stage(stage.config())
    except (TypeError, ValueError) as exc:
        raise RecipeError(f"recipe {where}: {exc}") from None
    return stage


def check_stage(config) -> None:
    """The ranges of a stage's schedule."""
    if config.iters < 1 or config.batch < 1:
        raise ValueError("iters and batch must be at least 1")
    if config.lr <= 0:
        raise ValueError(f"lr must be positive, got {config.lr}")
    if min(config.kl_weight, config.prior_kl_weight, config.kl_start, config.kl_ramp,
           config.val_every) < 0:
        raise ValueError("kl_weight, prior_kl_weight, kl_start, kl_ramp and val_every must "
                         "be >= 0")
    if not 0.0 <= config.posterior_share <= 1.0:
        raise ValueError(f"posterior_share must lie in [0, 1], got {config.posterior_share}")
    from segmentation.train import OPTIMISERS

    if config.optimiser not in OPTIMISERS:
        raise ValueError(f"optimiser must be one of {', '.join(OPTIMISERS)}, "
                         f"got {config.optimiser!r}")
    if not 0.0 <= config.momentum < 1.0 or min(config.warmup, config.keep_every) < 0:
        raise ValueError("momentum must lie in [0, 1), warmup and keep_every be >= 0")


def load_recipe(path: str | Path) -> Recipe:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise RecipeError(f"cannot read recipe {path}: {exc.strerror}") from None
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise RecipeError(f"recipe {path} is not a JSON file") from None
    return parse_recipe(doc, str(path))


def recipe_names() -> list[str]:
    """The shipped segmentation recipes (the zoo's other files train other models)."""
    return sorted(p.stem for p in RECIPES_DIR.glob("*.json")
                  if json.loads(p.read_text()).get("kind") in KINDS)


def named_recipe(name: str) -> Recipe:
    if name not in recipe_names():
        raise RecipeError(f"no recipe {name!r}; the shipped ones are "
                          f"{', '.join(recipe_names())} (or give --recipe FILE)")
    return load_recipe(RECIPES_DIR / f"{name}.json")
