import json

import pytest

from picksim.config import SceneConfig
from picksim.errors import UsageError


def test_defaults_match_design():
    c = SceneConfig()
    assert (c.tote_length, c.tote_width, c.tote_depth) == (0.60, 0.40, 0.30)
    assert (c.bags_min, c.bags_max) == (6, 20)
    assert c.grid_shape == (160, 240)


def test_from_dict_round_trip():
    c = SceneConfig(rim_contrast=0.9, bags_max=9)
    assert SceneConfig.from_dict(c.to_dict()) == c


@pytest.mark.parametrize("data, words", [
    ({"no_such_knob": 1}, "unknown scene config keys: no_such_knob"),
    ({"rim_contrast": 1.5}, "rim_contrast must lie in [0, 1]"),
    ({"bags_max": 2.5}, "needs an integer"),
    ({"bags_min": 9, "bags_max": 8}, "bags_min <= bags_max"),
    ({"bag_width_range": [0.1]}, "needs 2 numbers"),
    ({"fold_contrast": "high"}, "needs a number"),
    ({"joined_pair_scope": 1}, "joined_pair_scope needs a string"),
    ({"joined_pair_scope": "row"}, "joined_pair_scope must be one of"),
])
def test_bad_values_name_the_problem(data, words):
    with pytest.raises(UsageError, match=words.replace("[", r"\[").replace("]", r"\]")):
        SceneConfig.from_dict(data)


def test_load_reports_bad_files(tmp_path):
    with pytest.raises(UsageError, match="cannot read"):
        SceneConfig.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UsageError, match="not valid JSON"):
        SceneConfig.load(bad)
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"packing_tightness": 1.0}))
    assert SceneConfig.load(good).packing_tightness == 1.0
