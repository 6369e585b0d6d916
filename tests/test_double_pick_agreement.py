"""experiments/double_pick_agreement.py: its tallies, and a run of merged ground truth replayed."""


import pytest
from experiment_script import load_script

from picksim.bench.harness import RunSpec, run
from picksim.errors import UsageError

double_pick_agreement = load_script("double_pick_agreement")


def pick(kind, on_merge=True, split=None, matches=True, merging=0, samples=16):
    return {"kind": kind, "on_merge": on_merge, "cups_on_both": on_merge, "samples": samples,
            "samples_merging": merging, "samples_split": split, "replay_matches": matches}


def test_double_picks_are_counted_per_seam_kind_with_the_samples_mean_split():
    doubles = [pick("flush_end", split=0.25, merging=15), pick("flush_end", False, 0.75, merging=4),
               pick("step", split=None, merging=16, samples=0), pick("apart", False, matches=False)]
    result = double_pick_agreement.summarise(doubles, attempts=100)
    rows = result["rows"]
    assert result["doubles"] == 4 and result["replays_differing"] == 1
    assert rows["flush_end"] == {"doubles": 2, "on_merge": 1, "cups_on_both": 1,
                                 "samples_split": pytest.approx(0.5), "most_samples_merging": 1}
    assert rows["step"]["most_samples_merging"] == 0  # a run without samples merges none
    assert rows["step"]["samples_split"] is None and rows["flush_side"]["doubles"] == 0
    assert rows["apart"]["on_merge"] == 0


@pytest.mark.slow
def test_merged_ground_truth_double_picks_replay_and_sit_on_seams(tmp_path, small_config):
    folder = tmp_path / "merge"
    run(RunSpec.from_fields(model="oracle-merge", merge=1.0, grasps=12, seed=1), folder, workers=1,
        scene_config=small_config, progress=False)
    result = double_pick_agreement.measure([folder])
    (measured,) = result["runs"].values()
    assert measured["label"].startswith("oracle-merge")
    assert sum(result["starting_totes"]["touching_pairs"].values()) > 0
    assert measured["doubles"] >= 1 and measured["replays_differing"] == 0
    assert sum(r["doubles"] for r in measured["rows"].values()) == measured["doubles"]
    # every touching pair is merged, so a double pick of two touching bags is on a merge
    assert all(p["on_merge"] for p in measured["picks"] if p["kind"] != "apart")
    assert measured["label"] in double_pick_agreement.markdown({"command": "c", "commit": "x",
                                                               "machine": "m", **result}, "f")
    double_pick_agreement.figure(result, tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 1000
    with pytest.raises(UsageError):
        double_pick_agreement.measure([tmp_path / "nothing"])
