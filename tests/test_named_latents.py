"""Every shipped latent model by name: `picksim run --model latent-placed` needs no
--weights and picks as the same file given by --weights does; each name's file is the form
the name promises, and a checkpoint of another form is refused with one line."""

from __future__ import annotations

import json

import pytest

from picksim.bench.registry import BUILTINS, LATENT_FORMS, WEIGHTS_DIR, latent_rule
from picksim.bench.run_options import SampleOptions
from picksim.cli import main
from segmentation.checkpoint import load
from segmentation.inference import REFERENCE_RULE, TEXT_RULE
from segmentation.latent_build import form_of

NAMED = {"latent": ("latent.pt", "reference"), "latent-shared": ("latent_shared.pt", "shared"),
         "latent-conv": ("latent_conv.pt", "text"),
         "latent-placed": ("latent_placed.pt", "placed"),
         "latent-spatial": ("latent_spatial.pt", "spatial"),
         "latent-conv-zero": ("latent_conv_zero.pt", "text"),
         "latent-coords": ("latent_coords.pt", "coords")}


def test_each_named_latent_loads_its_own_shipped_file_of_its_form():
    assert set(LATENT_FORMS) == set(NAMED)
    for name, (file, form) in NAMED.items():
        entry = BUILTINS[name]
        assert entry.weights_path(None) == WEIGHTS_DIR / file
        assert entry.options is SampleOptions  # --mode confidence, mean or union
        assert form_of(load(WEIGHTS_DIR / file, "latent")[1]) == form, name


def test_the_reference_forms_merge_samples_by_the_reference_constants():
    assert latent_rule("latent") == REFERENCE_RULE == latent_rule("latent-coords")
    assert latent_rule("latent-shared") == REFERENCE_RULE
    assert latent_rule("latent-conv") == TEXT_RULE == latent_rule("latent-placed")
    assert REFERENCE_RULE.needed(16, 0.9) == 14 and TEXT_RULE.needed(16, 0.9) == 15


def test_a_checkpoint_of_another_form_is_refused_naming_its_model(tmp_path, capsys):
    assert main(["run", "--model", "latent", "--weights", str(WEIGHTS_DIR / "latent_conv.pt"),
                 "--grasps", "1", "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "text form" in err and "--model latent-conv" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_an_unknown_name_lists_the_known_ones(capsys):
    assert main(["run", "--model", "latent-plaice", "--grasps", "1"]) == 2
    err = capsys.readouterr().err
    assert "latent-placed" in err and "latent-spatial" in err and len(err.splitlines()) == 1


@pytest.mark.slow
def test_a_named_latent_picks_as_its_file_given_by_weights(tmp_path, capsys):
    common = ["--p", "0.9", "--samples", "2", "--grasps", "1", "--workers", "1",
              "--config", "tests/tiny_tote.json"]
    assert main(["run", "--model", "latent-placed", *common, "--out",
                 str(tmp_path / "named")]) == 0
    copy = tmp_path / "placed_copy.pt"
    copy.write_bytes((WEIGHTS_DIR / "latent_placed.pt").read_bytes())
    assert main(["run", "--model", "latent-placed", "--weights", str(copy), *common, "--out",
                 str(tmp_path / "file")]) == 0

    def records(folder):
        rows = [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines()]
        return [{k: v for k, v in r.items() if k not in ("timings", "model")} for r in rows]

    named = records(tmp_path / "named")
    assert named == records(tmp_path / "file") and len(named) >= 1
    first = json.loads((tmp_path / "named" / "records.jsonl").read_text().splitlines()[0])
    assert first["model"] == "latent-placed confidence p=0.9 K=2"


def test_eval_refuses_a_checkpoint_of_another_form_too(tmp_path, capsys):
    assert main(["eval", "--model", "latent-conv", "--weights",
                 str(WEIGHTS_DIR / "latent_placed.pt"), "--data", str(tmp_path),
                 "--out", str(tmp_path / "eval")]) == 2
    err = capsys.readouterr().err
    assert "placed form" in err and "--model latent-placed" in err and len(err.splitlines()) == 1


def test_the_rule_ablation_is_latents_model_and_samples_under_the_texts_rule(tmp_path):
    from lab.rules import latent_text_rule

    from picksim.bench.harness import RunSpec
    from picksim.errors import UsageError

    named = BUILTINS["latent"].build(RunSpec(model="latent"))
    ablation = latent_text_rule(RunSpec(model="lab.rules:latent_text_rule"))
    assert named.rule == REFERENCE_RULE and ablation.rule == TEXT_RULE
    assert all(a.equal(b) for a, b in zip(named.model.state_dict().values(),
                                          ablation.model.state_dict().values(), strict=True))
    with pytest.raises(UsageError, match="--model latent-conv"):  # a file of another form
        latent_text_rule(RunSpec(model="lab.rules:latent_text_rule",
                                 weights=str(WEIGHTS_DIR / "latent_conv.pt")))
