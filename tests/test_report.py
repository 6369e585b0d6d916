import base64
import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from picksim.bench.harness import RunSpec, run
from picksim.bench.replay import attempt_picture, replay
from picksim.bench.report import build_report, gallery_indices
from segmentation.prediction import Prediction, SampleSet

CELLS = Path(__file__).resolve().parents[1] / "assets" / "cells"


@pytest.fixture(scope="module")
def small_run(tmp_path_factory, small_config):
    out = tmp_path_factory.mktemp("run")
    run(RunSpec(grasps=6, seed=2), out, workers=1, scene_config=small_config, progress=False)
    return out


def test_gallery_takes_every_double_and_a_seeded_sample():
    records = ([{"outcome": "double"}] * 3 + [{"outcome": "miss"}] * 10
               + [{"outcome": "single"}] * 10)
    chosen = gallery_indices(records, sample=4)
    assert [i for i in chosen if records[i]["outcome"] == "double"] == [0, 1, 2]
    assert sum(records[i]["outcome"] == "miss" for i in chosen) == 4
    assert sum(records[i]["outcome"] == "single" for i in chosen) == 4
    assert chosen == gallery_indices(records, sample=4) == sorted(chosen)


def test_replay_gives_the_recorded_outcome(small_run):
    import json
    records = [json.loads(line) for line in
               (small_run / "records.jsonl").read_text().splitlines()]
    for index in (0, len(records) - 1):
        replayed = replay(small_run, index)
        assert replayed.matches, replayed.differences
        assert replayed.outcome["outcome"] == records[index]["outcome"]


@pytest.mark.slow
def test_report_has_an_entry_per_double_and_images_decode(tmp_path):
    import json

    from picksim.robot.cell import CellConfig

    # Every touching pair merged, on the protocol's tote and 2.3's cell (no leaks: creases
    # may let a merged grasp's second bag drop): episode 0 of seed 0 double-picks from its
    # sixth attempt on (a flush layer's merged masks).
    merged = tmp_path / "merged"
    run(RunSpec.from_fields(model="oracle-merge", merge=1.0, grasps=6, seed=0), merged, workers=1,
        progress=False, cell_config=CellConfig.load(str(CELLS / "no_leak.json")))
    records = [json.loads(line) for line in (merged / "records.jsonl").read_text().splitlines()]
    doubles = sum(r["outcome"] == "double" for r in records)
    assert doubles >= 1
    out = tmp_path / "report.html"
    entries = build_report([merged], out, sample=2, progress=False)
    text = out.read_text()
    assert text.count("data-outcome='double'") == doubles
    assert entries == len(gallery_indices(records, 2))
    images = re.findall(r"src='data:image/png;base64,([^']+)'", text)
    assert len(images) == entries > 0
    for data in images:
        image = cv2.imdecode(np.frombuffer(base64.b64decode(data), np.uint8), cv2.IMREAD_COLOR)
        assert image is not None and image.shape[0] > 100
    assert "replay differs" not in text


def test_replay_command_writes_a_png_and_checks(small_run, tmp_path):
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "replay", str(small_run),
                             "--attempt", "0", "--out", str(tmp_path / "first.png")],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "replay matches the record" in result.stdout
    assert (tmp_path / "first.png").read_bytes()[:4] == b"\x89PNG"
    default = subprocess.run([sys.executable, "-m", "picksim.cli", "replay", str(small_run),
                              "--attempt", "0"], capture_output=True, text=True, cwd=tmp_path)
    assert default.returncode == 0 and (tmp_path / "attempt_00000.png").is_file()
    bad = subprocess.run([sys.executable, "-m", "picksim.cli", "replay", str(small_run),
                          "--attempt", "999", "--out", str(tmp_path / "x.png")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--attempt must lie in" in bad.stderr


def test_replay_of_a_tampered_record_says_so_and_exits_1(small_run, tmp_path):
    import json
    import shutil
    copy = tmp_path / "copy"
    shutil.copytree(small_run, copy)
    lines = (copy / "records.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    first["sealed_cups"] += 1
    (copy / "records.jsonl").write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "replay", str(copy),
                             "--attempt", "0", "--out", str(tmp_path / "a.png")],
                            capture_output=True, text=True)
    assert result.returncode == 1 and "DIFFERS" in result.stdout and "sealed_cups" in result.stdout


def test_a_latent_attempt_picture_shows_its_samples(small_run):
    replayed = replay(small_run, 0)
    plain = attempt_picture(replayed)
    masks = replayed.prediction.masks
    draws = tuple(SampleSet(masks[: k + 1], np.ones(k + 1)) for k in range(2))
    latent = dataclasses.replace(replayed, prediction=Prediction(
        masks, replayed.prediction.scores, samples=draws))
    picture = attempt_picture(latent)
    assert picture.shape == (2 * plain.shape[0], plain.shape[1], 3)
    assert np.array_equal(picture[: plain.shape[0]], plain)


def test_a_run_on_a_leaky_cell_replays_on_that_cell_and_not_on_another(tmp_path, small_config):
    """The cell is stored with the run: its attempts replay to the recorded verdicts, leaks
    included; a 2.3 run folder (no cell stored, creases in its scene) replays on the cell of
    then."""
    import json

    from picksim.robot.cell import CellConfig
    from picksim.robot.seal import Leaks
    leaky = CellConfig(leaks=Leaks(film_crease_density=9.0, edge_leak_length=0.0135))
    run(RunSpec(grasps=6, seed=2), tmp_path, workers=1, scene_config=small_config,
        progress=False, cell_config=leaky)
    records = [json.loads(line) for line in (tmp_path / "records.jsonl").read_text().split("\n")
               if line]
    reasons = {c["reason"] for r in records for c in r["cups"]}
    assert reasons & {"crease", "edge"}  # the leaks took part
    edged = [i for i, r in enumerate(records) if any(c["reason"] == "edge" for c in r["cups"])]
    assert edged
    for index in {0, edged[0], len(records) - 1}:
        assert replay(tmp_path, index).matches
    stored = json.loads((tmp_path / "run.json").read_text())
    old = {k: v for k, v in stored.items() if k != "cell"}
    old["scene"] = {**stored["scene"], "film_crease_density": 9.0}  # how 2.3 stored it
    (tmp_path / "run.json").write_text(json.dumps(old))
    assert not replay(tmp_path, edged[0]).matches  # 2.3's cell had no border to leak at
