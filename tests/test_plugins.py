"""A user's model enters the benchmark by import path or entry point (docs/USAGE.md,
"Regression-test your own model"); the worked example is examples/height_edges.py."""

import importlib.metadata
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from examples.height_edges import HeightEdgeSegmenter
from picksim.bench import registry
from picksim.bench.registry import make_segmenter
from picksim.bench.runspec import RunSpec
from picksim.errors import UsageError

ROOT = Path(__file__).resolve().parents[1]


def observation(height: np.ndarray, grey: np.ndarray) -> SimpleNamespace:
    return SimpleNamespace(height=height.astype(np.float32),
                           color=np.repeat(grey[..., None], 3, axis=2).astype(np.uint8))


def two_boxes(second_height: float, rim: int) -> SimpleNamespace:
    """Two 40 x 40 px boxes side by side at 0.03 m and `second_height`, with a grey rim of
    brightness `rim` (of 255) along the second box's left edge, on a 1 px gap-free seam."""
    height, grey = np.zeros((60, 100)), np.full((60, 100), 120)
    height[10:50, 10:50], height[10:50, 50:90] = 0.03, second_height
    grey[10:50, 50] = rim
    return observation(height, grey)


def test_the_example_separates_bags_at_different_heights():
    found = HeightEdgeSegmenter().predict(two_boxes(0.05, rim=120))
    assert len(found.masks) == 2
    assert sorted(int(m.sum()) for m in found.masks) == [1600, 1600]


def test_the_example_separates_flush_bags_with_a_visible_rim():
    assert len(HeightEdgeSegmenter().predict(two_boxes(0.03, rim=250)).masks) == 2


def test_the_example_merges_flush_bags_with_a_faint_rim():
    (merged,) = HeightEdgeSegmenter().predict(two_boxes(0.03, rim=125)).masks
    assert merged.sum() == 3200


def test_the_example_finds_nothing_on_an_empty_tote():
    assert len(HeightEdgeSegmenter().predict(observation(np.zeros((20, 20)),
                                                         np.zeros((20, 20)))).masks) == 0


def test_an_import_path_builds_the_users_segmenter():
    segmenter = make_segmenter(RunSpec(model="examples.height_edges:make_segmenter"))
    assert isinstance(segmenter, HeightEdgeSegmenter)
    assert RunSpec(model="examples.height_edges:make_segmenter").label == \
        "examples.height_edges:make_segmenter"


def test_an_entry_point_builds_the_users_segmenter(monkeypatch):
    point = importlib.metadata.EntryPoint("edges", "examples.height_edges:make_segmenter",
                                          registry.PLUGIN_GROUP)
    monkeypatch.setattr(registry.importlib.metadata, "entry_points",
                        lambda group: [point] if group == registry.PLUGIN_GROUP else [])
    registry._plugin.cache_clear()
    try:
        assert isinstance(make_segmenter(RunSpec(model="edges")), HeightEdgeSegmenter)
        with pytest.raises(UsageError, match="choose from oracle, .*, edges or give"):
            RunSpec(model="nothing").validate()
    finally:
        registry._plugin.cache_clear()


@pytest.mark.parametrize("name, words", [
    ("no_such_module:factory", "cannot import no_such_module"),
    ("json:no_such_factory", "json has no callable no_such_factory"),
    ("builtins:str", "returned a str, which has no predict"),
    ("json:loads", "the factory failed: TypeError"),
    (":factory", "written pkg.module:factory"),
])
def test_a_broken_plugin_is_a_usage_error(name, words):
    with pytest.raises(UsageError, match=words):
        make_segmenter(RunSpec(model=name))


@pytest.mark.slow
def test_the_example_runs_as_a_benchmark_model(tmp_path):
    config = tmp_path / "small.json"
    config.write_text(json.dumps({"bags_min": 6, "bags_max": 6}))
    result = subprocess.run(
        [sys.executable, "-m", "picksim.cli", "run", "--model",
         "examples.height_edges:make_segmenter", "--grasps", "4", "--workers", "2",
         "--config", str(config), "--out", str(tmp_path / "run")],
        cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["model"] == "examples.height_edges:make_segmenter"
    assert summary["attempts"] >= 4 and summary["singles"] + summary["double_picks"] >= 1
