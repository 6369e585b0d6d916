import json

import numpy as np
import pytest
from pycocotools import mask as mask_utils
from pycocotools.coco import COCO

from picksim.bench.harness import episode_seed
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.sim.dataset import generate, parse_split, scene_seed

CONFIG = SceneConfig(bags_min=6, bags_max=7)


def test_parse_split():
    assert parse_split("train=3,val=1", 4) == {"train": 3, "val": 1}
    assert parse_split(None, 20) == {"train": 18, "val": 2}
    for text, scenes in [("train=3,val=2", 4), ("train", 4), ("a=1,a=3", 4), ("1x=4", 4)]:
        with pytest.raises(UsageError):
            parse_split(text, scenes)
    with pytest.raises(UsageError, match="positive"):
        parse_split(None, 0)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    paths = generate(out, 4, "train=3,val=1", seed=7, config=CONFIG, workers=1, progress=False)
    return out, paths


def test_data_set_scenes_are_never_the_robots_totes():
    for seed in (0, 2026):
        scenes = {scene_seed(seed, i) for i in range(6000)}
        assert scenes.isdisjoint(episode_seed(seed, e) for e in range(6000))


def test_dataset_loads_with_pycocotools_and_masks_match(dataset):
    out, paths = dataset
    for split, count in (("train", 3), ("val", 1)):
        coco = COCO(str(paths[split]))
        assert len(coco.imgs) == count
        assert SceneConfig.from_dict(coco.dataset["info"]["scene_config"]) == CONFIG
        for image in coco.imgs.values():
            color = (out / "images" / image["file_name"])
            height = (out / "images" / image["height_file"])
            assert color.exists() and height.exists()
            anns = coco.loadAnns(coco.getAnnIds(imgIds=image["id"]))
            assert anns
            for ann in anns:
                mask = coco.annToMask(ann)
                assert mask.sum() > 0 and mask.sum() == ann["area"]
                ys, xs = np.nonzero(mask)
                x, y, w, h = ann["bbox"]
                assert (x, y, w, h) == (xs.min(), ys.min(), xs.max() - xs.min() + 1,
                                        ys.max() - ys.min() + 1)
                assert mask_utils.area(ann["segmentation"]) == ann["area"]


def test_resume_finishes_what_a_killed_run_left(dataset, tmp_path):
    out, paths = dataset
    before = paths["train"].read_text()
    log = out / "progress.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:2]) + "\n" + lines[2][:40])  # a torn third record
    (out / "images" / "train" / "000003_color.png").unlink()
    generate(out, 4, "train=3,val=1", seed=7, config=CONFIG, workers=1, progress=False)
    assert paths["train"].read_text() == before
    assert (out / "images" / "train" / "000003_color.png").exists()
    # Nothing left to do: a rerun only rewrites the same annotations.
    generate(out, 4, "train=3,val=1", seed=7, config=CONFIG, workers=1, progress=False)
    assert paths["train"].read_text() == before


def test_a_finished_scene_whose_images_were_deleted_is_made_again(dataset):
    out, paths = dataset
    before = paths["val"].read_text()
    image = out / "images" / "val" / "000004_height.png"
    kept = image.read_bytes()
    image.unlink()  # its record stays in progress.jsonl
    generate(out, 4, "train=3,val=1", seed=7, config=CONFIG, workers=1, progress=False)
    assert image.read_bytes() == kept
    assert paths["val"].read_text() == before


def test_other_settings_in_the_same_folder_are_refused(dataset):
    out, paths = dataset
    before = paths["train"].read_text()
    with pytest.raises(UsageError, match="other settings"):
        generate(out, 4, "train=3,val=1", seed=8, config=CONFIG, progress=False)
    assert paths["train"].read_text() == before


@pytest.mark.slow
def test_one_and_two_workers_give_the_same_data_set(dataset, tmp_path):
    out, paths = dataset
    two = generate(tmp_path / "two", 4, "train=3,val=1", seed=7, config=CONFIG, workers=2,
                   progress=False)
    for split in ("train", "val"):
        assert json.loads(two[split].read_text()) == json.loads(paths[split].read_text())
    for name in ("000001_color.png", "000002_height.png"):
        assert ((tmp_path / "two" / "images" / "train" / name).read_bytes()
                == (out / "images" / "train" / name).read_bytes())
