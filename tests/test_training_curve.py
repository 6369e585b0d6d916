"""experiments/training_curve.py: its intervals, the kept steps it finds, its cache, and
the one line it ends with when a folder is no training folder."""

import json
import subprocess
import sys

import numpy as np
import pytest
from experiment_script import load_script

from picksim.provenance import ROOT

curve = load_script("training_curve")


def test_an_interval_holds_its_mean_and_narrows_with_more_scenes():
    values = np.array([1.0, 2.0, 3.0, 4.0])
    few = curve.interval(values, seed=0)
    assert few["mean"] == 2.5 and few["low"] < 2.5 < few["high"]
    many = curve.interval(np.tile(values, 25), seed=0)
    assert many["high"] - many["low"] < few["high"] - few["low"]
    same = curve.interval(np.full(8, 0.3), seed=0)
    assert same["low"] == pytest.approx(0.3) and same["high"] == pytest.approx(0.3)


def test_a_pooled_share_weighs_scenes_by_their_pixels():
    """Two scenes: 10 pixels all split, 30 pixels none: the pooled share is 0.25, not the
    mean of the scenes' shares (0.5)."""
    pooled = curve.interval(np.array([10.0, 0.0]), seed=0, weights=np.array([10.0, 30.0]))
    assert pooled["mean"] == pytest.approx(0.25)
    assert np.isnan(curve.interval(np.zeros(3), 0, weights=np.zeros(3))["mean"])


def test_kept_steps_are_found_in_step_order(tmp_path):
    (tmp_path / "steps").mkdir()
    for name in ("model-1000.pt", "model-500.pt", "model-x.pt", "notes.txt"):
        (tmp_path / "steps" / name).write_text("")
    assert list(curve.kept_steps(tmp_path)) == [500, 1000]
    assert curve.kept_steps(tmp_path / "none") == {}


def test_the_cache_skips_a_torn_line(tmp_path):
    path = tmp_path / "c.jsonl"
    path.write_text(json.dumps({"arm": "a", "step": 500, "x": 1}) + "\n" + '{"arm": "a", "st')
    assert list(curve.read_cache(path)) == [("a", 500)]


def test_arms_are_name_equals_folder():
    assert curve.arms(["a=runs/x"]) == {"a": curve.Path("runs/x")}
    with pytest.raises(curve.UsageError, match="NAME=FOLDER"):
        curve.arms(["runs/x"])
    with pytest.raises(curve.UsageError, match="the matched baseline's"):
        curve.arms(["maskrcnn=runs/x"])


def test_a_folder_that_is_no_training_is_one_line_and_exit_2(tmp_path):
    done = subprocess.run([sys.executable, "experiments/training_curve.py", "--arm",
                           f"a={tmp_path}", "--baseline", str(tmp_path)], cwd=ROOT,
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "no training folder" in done.stderr


def test_each_row_names_the_commit_and_threads_it_was_measured_at():
    """Rows land across sessions: the table's last column is each record's own
    measured_at, and a record from before the field says so rather than borrowing the
    file's commit."""
    ci = {"mean": 0.1, "low": 0.0, "high": 0.2}
    seams = {"seal": {"split": ci, "spread": ci}, "flush_end": {"split": ci, "spread": ci}}
    def row(step, at=None):
        return {"step": step, "images_seen": 4 * step, "own_minus_other": ci,
                "own_minus_prior": ci, "diversity": ci, "seams": seams, "mask_ap": 0.3,
                "baseline": None, **({"measured_at": at} if at else {})}
    result = {"images": 32, "split": "val", "ap_images": 100, "samples": 16,
              "command": "python experiments/training_curve.py", "commit": "f" * 40,
              "arms": {"a": [row(500), row(1000, {"commit": "a" * 40 + "+dirty",
                                                   "threads": 2})]},
              "maskrcnn": [{**row(0, {"commit": "b" * 40, "threads": 1})}]}
    lines = curve.markdown(result).splitlines()
    arm_rows = [line for line in lines if line.startswith("| a |")]
    assert arm_rows[0].endswith("| not recorded |")
    assert arm_rows[1].endswith("| aaaaaaa+dirty, 2 threads |")
    assert lines[-1].endswith("| bbbbbbb, 1 thread |")
    assert all(line.count("|") == lines[4].count("|") for line in arm_rows)


def test_a_trend_is_the_slope_per_10k_images_from_its_first_step():
    """Points on a line y = 0.1 - 0.05 x (x in 10 k images) from step 1000 give slope
    -0.05 with a zero-width interval; the step-500 point off the line is left out; fewer
    than three checkpoints give no trend."""
    def row(step, value):
        return {"step": step, "images_seen": 4 * step, "own_minus_other": {"mean": value}}
    rows = [row(500, 9.0)] + [row(s, 0.1 - 0.05 * 4 * s / 1e4) for s in (1000, 2000, 3000)]
    fit = curve.trend(rows, "own_minus_other", 1000)
    assert fit["slope_per_10k"] == pytest.approx(-0.05)
    assert fit["low"] == pytest.approx(-0.05) and fit["high"] == pytest.approx(-0.05)
    assert fit["checkpoints"] == 3 and fit["to_step"] == 3000
    noisy = curve.trend([row(s, v) for s, v in ((1000, 0.0), (2000, -0.1), (3000, 0.05),
                                                (4000, -0.2))], "own_minus_other", 1000)
    assert noisy["low"] < noisy["slope_per_10k"] < noisy["high"]
    assert curve.trend(rows[:3], "own_minus_other", 1000) is None


def test_the_second_half_tells_an_early_rise_that_stopped_from_one_that_goes_on():
    """z's use falling from 0 to -0.1 by step 2000 and flat after: a slope from step 1000
    on, none over the second half (steps 2000-4000)."""
    ci = {"mean": 0.0, "low": 0.0, "high": 0.0}
    def row(step, value):
        return {"step": step, "images_seen": 4 * step, "own_minus_other": {"mean": value},
                "own_minus_prior": ci, "diversity": ci, "seams": {"seal": {"split": ci}}}
    rows = [row(1000, 0.0), row(1500, -0.05), *(row(s, -0.1) for s in (2000, 2500, 3000,
                                                                       3500, 4000))]
    found = curve.trends(rows)
    assert found["from_step_1000"]["own_minus_other"]["slope_per_10k"] < -0.01
    assert found["second_half"]["own_minus_other"]["from_step"] == 2000
    assert found["second_half"]["own_minus_other"]["slope_per_10k"] == pytest.approx(0.0)


def test_a_diverged_checkpoint_is_told_by_its_weights_and_its_log(tmp_path):
    """A NaN weight makes a checkpoint non-finite; records of such checkpoints (or, from
    before the field, with a NaN loss) are left out; the log gives the last finite and the
    first NaN logged step."""
    import torch
    layer = torch.nn.Linear(2, 2)
    assert curve.finite_weights(layer)
    with torch.no_grad():
        layer.weight[0, 0] = float("nan")
    assert not curve.finite_weights(layer)
    assert curve.measured_finite({"loss_own_posterior": 1.0})
    assert curve.measured_finite({"mask_ap": 0.3})
    assert not curve.measured_finite({"finite_weights": False})
    assert not curve.measured_finite({"loss_own_posterior": float("nan")})
    log = tmp_path / "train.jsonl"
    log.write_text("\n".join(json.dumps(r) for r in (
        {"step": 10, "loss": 1.0}, {"step": 10, "val": {}}, {"step": 20, "loss": 0.9},
        {"step": 30, "loss": float("nan")}, {"step": 40, "loss": float("nan")})) + '\n{"st')
    assert curve.divergence(tmp_path) == {"last_finite_logged_step": 20,
                                          "first_nonfinite_logged_step": 30}
    log.write_text(json.dumps({"step": 10, "loss": 1.0}) + "\n")
    assert curve.divergence(tmp_path)["first_nonfinite_logged_step"] is None


def test_the_figure_marks_where_an_arm_diverged(tmp_path, monkeypatch):
    """A line at the images seen when the loss became NaN (step 1100 at 4 a step), in
    every panel."""
    import matplotlib.pyplot as plt
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)
    ci = {"mean": 0.1, "low": 0.0, "high": 0.2}
    seams = {"seal": {"split": ci, "spread": ci}, "flush_end": {"split": ci, "spread": ci}}
    rows = [{"step": s, "images_seen": 4 * s, "own_minus_other": ci, "own_minus_prior": ci,
             "seams": seams, "mask_ap": 0.3} for s in (500, 1000)]
    result = {"images": 32, "split": "val", "samples": 16, "arms": {"a": rows}, "maskrcnn": [],
              "diverged": {"a": {"first_nonfinite_logged_step": 1100, "checkpoints": [1500]}}}
    path = tmp_path / "curve.png"
    curve.curve_figure(result, path)
    assert path.stat().st_size > 0
    for ax in figures[0].axes:
        assert any(list(line.get_xdata()) == [4400, 4400] for line in ax.lines)


def test_a_stage_from_a_kept_step_counts_on_from_that_step(tmp_path):
    """A second stage whose first kept model started from stage-a/steps/model-5000.pt
    counts its kept steps 500 and 1000 as 5500 and 6000 and is paired with the baseline
    named maskrcnn+5000; a training from shipped weights starts at 0."""
    import torch

    from segmentation.checkpoint import FORMAT

    def training(folder, init):
        (folder / "steps").mkdir(parents=True)
        for step in (500, 1000):
            torch.save({"format": FORMAT, "state_dict": {}, "meta": {"init": init}},
                       folder / "steps" / f"model-{step}.pt")
        return folder

    second = training(tmp_path / "two", {"checkpoint": str(tmp_path / "one" / "stage-a" /
                                                          "steps" / "model-5000.pt")})
    first = training(tmp_path / "one", {"checkpoint": "assets/weights/maskrcnn.pt"})
    assert curve.start_step(second) == 5000 and curve.start_step(first) == 0
    assert curve.start_step(tmp_path / "none") == 0
    assert list(curve.kept_steps(second, curve.start_step(second))) == [5500, 6000]
    assert curve.baseline_name(5000) == "maskrcnn+5000" and curve.baseline_name(0) == "maskrcnn"
    (second / "steps" / "model-500.pt").write_text("not a checkpoint")
    with pytest.raises(curve.UsageError, match="corrupt or not a torch file"):
        curve.start_step(second)


def test_a_continuing_stage_fits_its_own_steps():
    """A stage two kept at 5500-7000 from step 5000: the window from step 1000 starts at its
    first checkpoint, 5500, and its second half at 6000 (halfway from 5000 to 7000)."""
    ci = {"mean": 0.0, "low": 0.0, "high": 0.0}
    rows = [{"step": s, "images_seen": 4 * s, "own_minus_other": {"mean": -s / 1e4},
             "own_minus_prior": ci, "diversity": ci, "seams": {"seal": {"split": ci}}}
            for s in (5500, 6000, 6500, 7000)]
    found = curve.trends(rows, start=5000)
    assert found["from_step_1000"]["own_minus_other"]["from_step"] == 5500
    assert found["second_half"]["own_minus_other"]["from_step"] == 6000
    assert found["second_half"]["own_minus_other"]["checkpoints"] == 3
    assert found["second_half"]["own_minus_other"]["slope_per_10k"] == pytest.approx(-0.25)
