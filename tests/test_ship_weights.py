"""experiments/release/ship_weights.py: a card's stage times, and the earlier stage the
last one started from a kept step of, counted to that step."""

import json

from experiment_script import load_script

ship = load_script("release/ship_weights")


def write_log(path, records):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(r) + "\n" for r in records))


def test_resumed_segments_add_up_and_until_stops_at_its_step(tmp_path):
    log = tmp_path / "train.jsonl"  # a run resumed after step 20: its clock restarts
    write_log(log, [{"step": 10, "seconds": 5.0}, {"step": 20, "seconds": 10.0},
                    {"resumed": True}, {"step": 30, "seconds": 4.0},
                    {"step": 40, "seconds": 8.0}])
    assert ship.training_seconds(log) == 18.0
    assert ship.training_seconds(log, until=30) == 14.0
    assert ship.training_seconds(log, until=20) == 10.0


def test_a_start_from_a_kept_step_of_an_earlier_stage_is_found(tmp_path):
    steps = tmp_path / "stage-one" / "steps"
    steps.mkdir(parents=True)
    start = ship.kept_start(tmp_path, {"checkpoint": str(steps / "model-5000.pt")})
    assert start == ((tmp_path / "stage-one").resolve(), 5000)
    assert ship.kept_start(tmp_path, {"checkpoint": str(tmp_path / "other.pt")}) is None
    assert ship.kept_start(tmp_path, None) is None


def test_an_eval_folder_without_metrics_or_rows_is_one_line_and_exit_2(tmp_path):
    import subprocess
    import sys

    from picksim.provenance import ROOT

    card = ROOT / "assets" / "weights" / "latent.json"
    before = card.read_bytes()
    done = subprocess.run([sys.executable, "experiments/release/ship_weights.py", "--kind",
                           "latent", "--eval", str(tmp_path)], cwd=ROOT, capture_output=True,
                          text=True)
    assert done.returncode == 2 and "no metrics.json" in done.stderr
    assert done.stderr.strip().count("\n") == 0
    assert card.read_bytes() == before  # the card is left as it was
    (tmp_path / "metrics.json").write_text(json.dumps({"rows": {}, "data": "d", "split": "s",
                                                       "timing": {}}))
    done = subprocess.run([sys.executable, "experiments/release/ship_weights.py", "--kind",
                           "latent", "--eval", str(tmp_path)], cwd=ROOT, capture_output=True,
                          text=True)
    assert done.returncode == 2 and "has no rows of" in done.stderr
    assert done.stderr.strip().count("\n") == 0
    assert card.read_bytes() == before
