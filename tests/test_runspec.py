"""A run's spec holds the options its model reads, and reads the flat run.json of old."""

from __future__ import annotations

import json

import pytest

from picksim.bench.harness import RunSpec, run
from picksim.bench.registry import BUILTINS
from picksim.bench.regress import baseline_fields
from picksim.bench.run_options import (
    BleedOptions,
    MergeOptions,
    NoOptions,
    PluginOptions,
    SampleOptions,
)
from picksim.errors import UsageError

# run.json's "run" as protocol 2.4 and older wrote it: every option of every model.
FLAT = {"model": "oracle-merge", "mode": "confidence", "p": 0.9, "samples": 16, "erode": 0,
        "merge": 0.5, "bleed": 2, "weights": None, "seed": 3, "grasps": 8, "max_picks": 30,
        "max_misses_in_a_row": 3}


def test_each_model_holds_only_the_options_it_reads():
    assert RunSpec(model="maskrcnn").resolved().options == NoOptions()
    assert RunSpec(model="latent").resolved().options == SampleOptions()
    assert RunSpec(model="oracle-bleed").resolved().options == BleedOptions()
    assert BUILTINS["oracle-merge"].options is MergeOptions
    assert not hasattr(RunSpec(model="maskrcnn").resolved().options, "p")


def test_a_spec_is_a_plain_value_until_resolved():
    """Making a spec looks nothing up: an unknown model is refused when it is resolved."""
    spec = RunSpec(model="no.such.module:factory")
    assert spec.options is None
    with pytest.raises(UsageError, match="cannot import no.such.module"):
        spec.resolved()
    given = RunSpec(model="latent", options=SampleOptions(p=0.8))
    assert given.resolved() is given


def test_flat_fields_go_to_the_models_options_and_a_foreign_option_is_refused():
    spec = RunSpec.from_fields(model="latent", p=0.8, erode=2, seed=5)
    assert spec.options == SampleOptions(p=0.8) and (spec.erode, spec.seed) == (2, 5)
    with pytest.raises(UsageError, match="p: not an option of --model maskrcnn"):
        RunSpec.from_fields(model="maskrcnn", p=0.9)
    with pytest.raises(UsageError, match="colour: not a run setting"):
        RunSpec.from_fields(model="oracle", colour=1)


def test_run_json_is_nested_and_reads_back_and_the_flat_form_of_old_reads_too():
    spec = RunSpec.from_fields(model="oracle-merge", merge=0.5, seed=3, grasps=8)
    stored = spec.to_dict()
    assert stored["options"] == {"merge": 0.5} and "p" not in stored
    assert RunSpec.from_dict(json.loads(json.dumps(stored))) == spec
    assert RunSpec.from_dict(FLAT) == spec  # the latent's options of the flat form dropped


def test_a_spec_with_another_models_options_is_refused():
    with pytest.raises(UsageError, match="reads SampleOptions, not MergeOptions"):
        RunSpec(model="latent", options=MergeOptions()).validate()
    with pytest.raises(UsageError, match="reads SampleOptions, not PluginOptions"):
        RunSpec(model="latent", options=PluginOptions()).validate()
    with pytest.raises(UsageError, match="--merge must lie in"):
        RunSpec(model="oracle-merge", options=MergeOptions(1.5)).validate()
    with pytest.raises(UsageError, match="--px must be at least 1"):
        RunSpec(model="oracle-bleed", options=BleedOptions(0)).validate()
    PluginOptions().validate()
    with pytest.raises(UsageError, match="--samples must be at least 1"):
        PluginOptions(samples=0).validate()


def test_a_baseline_entry_names_what_differs_from_the_defaults_by_flat_name():
    assert baseline_fields(RunSpec.from_fields(model="latent", p=0.9, seed=4)) == \
        {"model": "latent"}
    assert baseline_fields(RunSpec.from_fields(model="latent", mode="mean", erode=2)) == \
        {"model": "latent", "mode": "mean", "erode": 2}


def test_a_folder_with_a_flat_run_json_resumes_where_it_stopped(tmp_path, small_config):
    spec = RunSpec.from_fields(model="oracle-merge", merge=0.5, seed=3, grasps=4)
    out = tmp_path / "run"
    first = run(spec, out, workers=1, scene_config=small_config, progress=False)
    marker = out / "run.json"
    settings = json.loads(marker.read_text())
    marker.write_text(json.dumps({**settings, "run": {**FLAT, "grasps": 4}}))  # as 2.4 wrote
    again = run(spec, out, workers=1, scene_config=small_config, progress=False)
    assert again["attempts"] == first["attempts"]
    longer = run(RunSpec.from_fields(model="oracle-merge", merge=0.5, seed=3,
                                     grasps=first["attempts"] + 1), out, workers=1,
                 scene_config=small_config, progress=False)
    assert longer["attempts"] > first["attempts"]
    assert json.loads(marker.read_text())["run"]["options"] == {"merge": 0.5}
    with pytest.raises(UsageError, match="other settings"):
        run(RunSpec.from_fields(model="oracle-merge", merge=0.4, seed=3, grasps=4), out,
            workers=1, scene_config=small_config, progress=False)
