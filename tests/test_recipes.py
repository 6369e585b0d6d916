"""One recipe per model: the shipped recipes are the models and schedules their shipped
weights were made with, bad recipes are refused with a line naming the problem, and
`picksim train` follows a recipe's stages (and resumes past the finished ones)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from card_fields import assert_card_describes

from picksim.bench.registry import WEIGHTS_DIR
from picksim.cli import main
from segmentation.checkpoint import read
from segmentation.recipes import (
    STAGE_FIELDS,
    RecipeError,
    named_recipe,
    parse_recipe,
    recipe_names,
)
from segmentation.train import TrainConfig
from segmentation.zoo import zoo

# segmentation recipe -> the shipped file it makes
SHIPPED = {name: Path(entry.weights).stem for name, entry in zoo().items()
           if entry.kind != "grasp_fcn"}  # the grasp policy's: tests/test_train_grasp_policy


def test_every_shipped_weights_file_has_its_zoo_file_and_every_zoo_file_its_weights():
    assert set(recipe_names()) == set(SHIPPED)
    assert {Path(e.weights).stem for e in zoo().values()} == {
        p.stem for p in WEIGHTS_DIR.glob("*.pt")}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_a_recipe_makes_the_model_its_card_describes(name):
    recipe = named_recipe(name)
    card = json.loads((WEIGHTS_DIR / f"{SHIPPED[name]}.json").read_text())
    assert recipe.kind == card["kind"]
    model_config = recipe.final_model_config()
    config = json.loads(json.dumps(vars(model_config)))  # tuples as lists
    assert_card_describes(card["model_config"], config, getattr(model_config, "form", None))
    last = recipe.stages[-1].config()
    # a card made before a field existed was trained with that field's default
    made_with = {k: card["train_config"].get(k, getattr(TrainConfig(), k)) for k in STAGE_FIELDS}
    assert {k: getattr(last, k) for k in STAGE_FIELDS} == made_with
    if "history" in card:  # made across protocols: the recipe takes its steps on one data set
        assert card["history"][-1]["iters"] == last.iters
        assert sum(h["iters"] for h in card["history"]) == recipe_steps(recipe)
    elif len(recipe.stages) == 1:  # a later stage starts from the stage before
        assert Path(card["init"]["checkpoint"]).name == Path(recipe.init).name


def recipe_steps(recipe) -> int:
    return sum(stage.config().iters for stage in recipe.stages)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_every_shipped_recipe_starts_from_what_a_clone_holds(name):
    from picksim_assets import shipped_path

    init = named_recipe(name).init
    assert init is None or shipped_path(init).is_file()


def good() -> dict:
    return {"name": "r", "version": 1, "kind": "latent", "description": "",
            "model": {}, "init": None, "stages": [{"name": "a", "iters": 2}]}


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.update(kind="yolo"), "kind must be one of maskrcnn, latent"),
    (lambda d: d.update(extra=1), "unknown keys"),
    (lambda d: d["model"].update(no_such_field=1), "['no_such_field'] are not fields"),
    (lambda d: d.update(kind="maskrcnn", model={"latent_dim": 8}), "unknown: ['latent_dim']"),
    (lambda d: (d.update(form="spatial"), d["model"].update(injection="bias")),
     "a spatial z needs the convs injection"),
    (lambda d: d["model"].update(layout="spatial"), "['layout'] are not fields of the paper's"),
    (lambda d: d.update(form="reference"), "its fields build the text form, not reference"),
    (lambda d: d.update(form="cells"), "form must be one of"),
    (lambda d: d.update(stages=[]), "needs a list of stages"),
    (lambda d: d["stages"][0].update(threads=4), "unknown stage fields ['threads']"),
    (lambda d: d["stages"][0].update(posterior_share=2.0), "posterior_share must lie in"),
    (lambda d: d["stages"][0].update(prior="placed"), "prior swaps a latent model's prior"),
    (lambda d: d.update(kind="maskrcnn", stages=[{"name": "a", "iters": 1,
                                                  "prior_only": True}]),
     "prior_only is for a latent model"),
    (lambda d: d["stages"].append({"name": "a", "iters": 1}), "stage names must differ"),
    (lambda d: d.update(summary="a model"), "name the weights file too"),
    (lambda d: d.update(weights="r.bin"), "weights must name a .pt file"),
    (lambda d: d.update(weights="r.pt", form="text", sample_rule="text"),
     "needs a summary"),
    (lambda d: d.update(weights="r.pt", summary="s", sample_rule="text"),
     "needs the form of its checkpoints"),
    (lambda d: d.update(weights="r.pt", summary="s", form="text", sample_rule="mine"),
     "sample_rule must be one of reference, text"),
    (lambda d: d.update(kind="maskrcnn", weights="r.pt", summary="s", form="text"),
     "form and sample_rule are a latent model's"),
])
def test_a_bad_recipe_is_refused_naming_the_problem(change, message):
    doc = good()
    parse_recipe(doc, "good.json")  # the unchanged one is fine
    change(doc)
    with pytest.raises(RecipeError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_recipe(doc, "bad.json")


def test_the_cli_refuses_a_bad_recipe_file_with_one_line(tmp_path, capsys):
    path = tmp_path / "r.json"
    doc = good()
    doc["stages"][0]["kl_start"] = -1
    path.write_text(json.dumps(doc))
    assert main(["train", "--recipe", str(path), "--data", str(tmp_path),
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "must be >= 0" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_train_follows_a_two_stage_recipe_and_resumes_past_a_finished_stage(tmp_path, capsys):
    from picksim.config import SceneConfig
    from picksim.sim.dataset import generate

    data = tmp_path / "data"
    generate(data, 4, "train=3,val=1", 0, SceneConfig(bags_min=3, bags_max=4), progress=False)
    recipe = {"name": "two", "version": 3, "kind": "latent", "description": "a test",
              "model": {"latent_dim": 8}, "init": None,
              "stages": [{"name": "decoder", "iters": 1, "batch": 2, "val_every": 0},
                         {"name": "prior", "iters": 1, "batch": 2, "val_every": 0,
                          "prior_only": True, "prior": "placed"}]}
    path = tmp_path / "two.json"
    path.write_text(json.dumps(recipe))
    out = tmp_path / "out"
    assert main(["train", "--recipe", str(path), "--data", str(data), "--out", str(out)]) == 0
    first = read(out / "stage-decoder" / "model.pt")
    final = read(out / "model.pt")
    assert first["meta"]["recipe"] == {"name": "two", "version": 3, "stage": "decoder"}
    assert final["meta"]["recipe"]["stage"] == "prior"
    assert final["config"]["prior"] == "placed" and final["config"]["latent_dim"] == 8
    assert final["meta"]["init"]["checkpoint"] == str(out / "stage-decoder" / "model.pt")
    stamp = (out / "stage-decoder" / "model.pt").stat().st_mtime_ns
    capsys.readouterr()
    assert main(["train", "--recipe", str(path), "--data", str(data), "--out", str(out),
                 "--resume"]) == 0
    assert (out / "stage-decoder" / "model.pt").stat().st_mtime_ns == stamp  # skipped


def test_the_documented_example_recipe_is_a_recipe():
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "SEGMENTATION.md").read_text()
    block = re.search(r"A recipe of your own.*?```json\n(.*?)```", text, re.DOTALL)
    recipe = parse_recipe(json.loads(block[1]), "docs/SEGMENTATION.md")
    assert recipe.model_config().injection == "bias" and len(recipe.stages) == 2


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[1] / "experiments" / "recipes")
                                        .glob("*.json")), ids=lambda p: p.stem)
def test_every_lab_recipe_parses_and_builds_its_model(path):
    from segmentation.checkpoint import KINDS
    from segmentation.recipes import load_recipe
    recipe = load_recipe(path)
    assert recipe.name == path.stem and recipe.stages
    KINDS[recipe.kind][1](recipe.final_model_config())
    for stage in recipe.stages:
        stage.config()


def test_the_registry_runs_every_shipped_model_of_the_zoo_by_its_name():
    from picksim.bench.registry import BUILTINS, LATENT_FORMS, eval_target

    for name, entry in zoo().items():
        assert BUILTINS[name].weights == entry.weights and BUILTINS[name].help == entry.summary
        assert (name in LATENT_FORMS) == (entry.kind == "latent")
        if entry.evaluates:
            kind, path, rule = eval_target(name, None)
            assert kind == entry.kind and path == WEIGHTS_DIR / entry.weights
            assert (rule is None) == (entry.kind == "maskrcnn")


def test_readme_lists_every_model_by_its_one_name():
    from picksim.bench.registry import BUILTINS

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    models = text[text.index("## The models"):text.index("## Commands")]
    assert [name for name in BUILTINS if f"`{name}`" not in models] == []
