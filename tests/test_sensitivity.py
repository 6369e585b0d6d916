import json

import pytest

from picksim.bench.sensitivity import cells, format_sheet, sensitivity


def test_the_sheet_holds_the_oracle_then_each_grid():
    grid = cells((0.0, 1.0), (2,))
    assert [c.folder for c in grid] == ["oracle", "merge-0", "merge-1", "bleed-2", "split"]
    assert grid[4].spec(10, 4).model == "oracle-split"
    assert grid[2].spec(10, 4).options.merge == 1.0 and grid[3].spec(10, 4).options.bleed == 2
    assert grid[2].spec(10, 4).label == "oracle-merge q=1"


@pytest.mark.slow
def test_merging_every_pair_double_picks_more_than_the_oracle_and_the_sheet_resumes(
        tmp_path, small_config):
    doc = sensitivity(tmp_path, grasps=40, seed=1, workers=1, scene_config=small_config,
                      merges=(1.0,), bleeds=(2,), progress=False)
    rows = {r["run"]: r for r in doc["rows"]}
    assert rows["oracle"]["double_picks"] == 0 and rows["oracle"]["circle_dpr"] == 0.0
    merged = rows["merge-1"]
    assert merged["planned_on_merge"] > 0 and merged["circle_dpr"] > 0.05
    assert merged["double_picks"] >= merged["merge_cups_on_two_bags_double"] > 0
    assert json.loads((tmp_path / "sensitivity.json").read_text())["rows"] == doc["rows"]
    assert (tmp_path / "sensitivity.png").read_bytes()[:4] == b"\x89PNG"
    assert "merge Q = 1" in format_sheet(doc["rows"])
    before = (tmp_path / "merge-1" / "records.jsonl").read_text()
    again = sensitivity(tmp_path, grasps=40, seed=1, workers=1, scene_config=small_config,
                        merges=(1.0,), bleeds=(2,), progress=False)
    assert again["rows"] == doc["rows"]  # nothing rerun, same sheet
    assert (tmp_path / "merge-1" / "records.jsonl").read_text() == before
