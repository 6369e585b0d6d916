"""Training a model by its recipe: each stage in a folder of its own (the last in `out`
itself, each earlier one in `out/stage-NAME`), the first started from the recipe's init
(or the caller's), each later one from the stage before, and every stage resumed where it
stopped. `picksim train` parses its flags and calls `train_recipe`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from picksim_assets import shipped_path
from segmentation.checkpoint import CheckpointError, load, read
from segmentation.recipes import Recipe, RecipeError, check_stage, fitted_config
from segmentation.train import train


def stage_folders(recipe: Recipe, out: Path) -> list[Path]:
    """Where each stage of `recipe` trains: the last in `out`, the others beneath it."""
    names = [s.name for s in recipe.stages]
    return [out if i == len(names) - 1 else out / f"stage-{n}" for i, n in enumerate(names)]


def finished(path: Path, iters: int) -> bool:
    """Whether a stage's model.pt is there with all of its steps (a rerun skips it)."""
    try:
        return path.is_file() and read(path)["meta"].get("iterations", 0) >= iters
    except CheckpointError:
        return False


def train_recipe(recipe: Recipe, data: Path, out: Path, *, stage: str | None = None,
                 init: str | Path | None = None, overrides: dict[str, Any] | None = None,
                 threads: int | None = None, seed: int = 0, resume: bool = False,
                 report: Callable[[str], None] = print) -> Path:
    """Train every stage of `recipe` (or the one named `stage`, from `init` or the stage
    before's model.pt) on the data set `data`; returns the last model.pt written.
    `overrides` (iters, batch, lr) apply to every stage trained. A recipe that cannot run
    as asked raises RecipeError; a bad data set or checkpoint, DataError or
    CheckpointError, each with a one-line reason."""
    names = [s.name for s in recipe.stages]
    if stage is not None and stage not in names:
        raise RecipeError(f"stage {stage}: recipe {recipe.name} has the stages "
                          f"{', '.join(names)}")
    first = names.index(stage) if stage else 0
    folders = stage_folders(recipe, out)
    start = init or (recipe.init if first == 0 else folders[first - 1] / "model.pt")
    previous = shipped_path(str(start)) if start else None
    for index, step in enumerate(recipe.stages):
        if index < first or (stage and index > first):
            continue
        last = index == len(recipe.stages) - 1
        folder = folders[index]
        config = step.config(threads=threads, seed=seed, **(overrides or {}))
        try:
            check_stage(config)
        except ValueError as exc:
            raise RecipeError(f"iters, batch, lr: {exc}") from None
        if not last and resume and finished(folder / "model.pt", config.iters):
            previous = folder / "model.pt"
            continue
        if step.train.get("prior_only"):
            if previous is None:
                raise RecipeError(f"recipe {recipe.name}'s stage {step.name} fits the prior "
                                  "of a trained latent model: it needs an init checkpoint")
            model_config = fitted_config(load(previous, "latent")[1], step.prior)
        else:
            model_config = recipe.model_config()
        if len(recipe.stages) > 1:
            report(f"train: recipe {recipe.name} v{recipe.version}, stage {index + 1} of "
                   f"{len(recipe.stages)}: {step.name} ({config.iters} steps) -> {folder}")
        previous = train(recipe.kind, data, folder, config, init=previous, resume=resume,
                         model_config=model_config,
                         recipe={"name": recipe.name, "version": recipe.version,
                                 "stage": step.name})
    assert previous is not None  # at least one stage ran or was skipped as finished
    return previous
