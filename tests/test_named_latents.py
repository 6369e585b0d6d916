"""Every shipped latent model by name: `picksim run --model latent-placed` needs no
--weights and picks as the same file given by --weights does."""

from __future__ import annotations

import json

import pytest

from picksim.bench.registry import BUILTINS, WEIGHTS_DIR
from picksim.cli import main


def test_each_named_latent_loads_its_own_shipped_file():
    for name, file in (("latent", "latent.pt"), ("latent-placed", "latent_placed.pt"),
                       ("latent-spatial", "latent_spatial.pt")):
        entry = BUILTINS[name]
        assert entry.weights_path(None) == WEIGHTS_DIR / file
        assert set(entry.modes) == {"confidence", "mean", "union"}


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
    assert main(["run", "--model", "latent", "--weights",
                 str(WEIGHTS_DIR / "latent_placed.pt"), *common, "--out",
                 str(tmp_path / "file")]) == 0

    def records(folder):
        rows = [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines()]
        return [{k: v for k, v in r.items() if k not in ("timings", "model")} for r in rows]

    named = records(tmp_path / "named")
    assert named == records(tmp_path / "file") and len(named) >= 1
    first = json.loads((tmp_path / "named" / "records.jsonl").read_text().splitlines()[0])
    assert first["model"] == "latent-placed confidence p=0.9 K=2"
