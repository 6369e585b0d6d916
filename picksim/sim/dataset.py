"""COCO-format data sets of tote scenes, generated in worker processes and resumable.

Layout of a data set folder:

    generate.json              what was asked for (config, seed, splits); a rerun must match
    progress.jsonl             one record per finished scene, appended as scenes finish
    images/<split>/<id>_color.png    RGB, 8 bit
    images/<split>/<id>_height.png   height above the tote floor, 16 bit, HEIGHT_SCALE m/unit
    annotations/<split>.json   COCO: one category, RLE masks, bbox, area (written last)

A scene's record is appended only after its images are in place (each written to a
temporary name and renamed), so a killed run resumes at the first scene without one.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from pycocotools import mask as mask_utils
from tqdm import tqdm

from picksim import __version__
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.outdir import claim_folder, write_atomic
from picksim.seeds import child_seed
from picksim.sim.bullet import BulletSim
from picksim.sim.observation import Observation, Viewer
from picksim.sim.scene import build_scene
from picksim.workers import LOCAL, Backend, ordered_map
from segmentation.jsonl import read_jsonl

HEIGHT_SCALE = 1e-4  # metres per unit of the 16-bit height PNG: 0.1 mm, up to 6.5 m
CATEGORY = {"id": 1, "name": "polybag", "supercategory": "item"}


@dataclass(frozen=True)
class SceneTask:
    """One scene to make: where it goes and the seed it follows from."""

    split: str
    index: int  # global across splits; the COCO image id is index + 1
    scene_seed: int


# Keeps data-set scenes apart from the robot's totes (harness.episode_seed derives from
# [seed, episode]): without it, episode e of a seed-0 run was training image e.
DATASET_STREAM = 1


def scene_seed(seed: int, index: int) -> int:
    """The seed of scene `index` of a data set generated with `seed`."""
    return child_seed(seed, index, DATASET_STREAM)


def parse_split(text: str | None, scenes: int) -> dict[str, int]:
    """'train=4198,val=463' -> {'train': 4198, 'val': 463}; counts must add up to `scenes`."""
    if scenes <= 0:
        raise UsageError(f"--scenes must be positive, got {scenes}")
    if text is None:
        val = round(scenes * 0.1)
        return {"train": scenes - val, "val": val} if val else {"train": scenes}
    split: dict[str, int] = {}
    for part in text.split(","):
        name, sep, count = part.partition("=")
        if not sep or not name.isidentifier() or not count.isdigit():
            raise UsageError(f"--split needs name=count pairs like train=90,val=10, got {text!r}")
        if name in split:
            raise UsageError(f"--split names {name} twice")
        split[name] = int(count)
    if sum(split.values()) != scenes:
        raise UsageError(f"--split counts add up to {sum(split.values())}, not --scenes {scenes}")
    return split


def plan_tasks(split: dict[str, int], seed: int) -> list[SceneTask]:
    tasks, index = [], 0
    for name, count in split.items():
        for _ in range(count):
            tasks.append(SceneTask(split=name, index=index, scene_seed=scene_seed(seed, index)))
            index += 1
    return tasks


def encode_png(image: np.ndarray) -> bytes:
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buffer = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buffer.tobytes()


def height_to_png(height: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(height / HEIGHT_SCALE), 0, 65535).astype(np.uint16)


def instance_annotations(instances: np.ndarray) -> list[dict[str, Any]]:
    """COCO annotation fields (without ids) for every instance visible in the id map."""
    annotations = []
    for instance in np.unique(instances):
        if instance == 0:
            continue
        mask = np.asfortranarray((instances == instance).astype(np.uint8))
        rle = mask_utils.encode(mask)
        annotations.append({
            "instance": int(instance), "category_id": CATEGORY["id"], "iscrowd": 0,
            "segmentation": {"size": [int(s) for s in rle["size"]],
                             "counts": rle["counts"].decode("ascii")},
            "area": float(mask_utils.area(rle)),
            "bbox": [float(v) for v in mask_utils.toBbox(rle)],
        })
    return annotations


_worker: dict[str, Any] = {}


def _init_worker(config: SceneConfig, out: Path) -> None:
    """Each worker process owns one PyBullet client for all of its scenes."""
    _worker["sim"] = BulletSim(config.time_step)
    _worker["config"] = config
    _worker["out"] = out
    _worker["viewer"] = Viewer.from_config(config)


def render_scene(sim: BulletSim, config: SceneConfig, seed: int, viewer: Viewer | None = None
                 ) -> tuple[Observation, dict[str, Any]]:
    """Build and observe one scene; returns the observation and facts about the drop."""
    scene = build_scene(sim, config, seed)
    observation = (viewer or Viewer.from_config(config)).observe(scene, scene.noise_rng())
    packs = sum(len(bag.plan.shape.compartments) > 1 for bag in scene.bags)
    facts = {"bags": len(scene.bags), "packs": packs, "attempt": scene.attempt,
             "resamples": dict(scene.resamples), "settle_steps": scene.settle_steps,
             "observed_share": float(observation.observed.mean())}
    return observation, facts


def _make_scene(task: SceneTask) -> dict[str, Any]:
    config, out = _worker["config"], _worker["out"]
    observation, facts = render_scene(_worker["sim"], config, task.scene_seed,
                                      _worker["viewer"])
    folder = out / "images" / task.split
    stem = f"{task.index + 1:06d}"
    color_name, height_name = f"{task.split}/{stem}_color.png", f"{task.split}/{stem}_height.png"
    write_atomic(folder / f"{stem}_color.png", encode_png(observation.color))
    write_atomic(folder / f"{stem}_height.png", encode_png(height_to_png(observation.height)))
    rows, cols = observation.color.shape[:2]
    return {"split": task.split, "index": task.index, "scene_seed": task.scene_seed,
            "file_name": color_name, "height_file": height_name, "width": cols, "height": rows,
            **facts, "annotations": instance_annotations(observation.instances)}


def read_progress(path: Path) -> dict[int, dict[str, Any]]:
    """Finished scenes by index; a torn last line (a killed run) is ignored."""
    return {record["index"]: record for record in read_jsonl(path)[0]}


def images_in_place(record: dict[str, Any], out: Path) -> bool:
    """Whether a finished scene's two images are still on disk: a record whose images were
    deleted since (a folder pruned to save space) is made again, not written into the
    annotations of images that are gone."""
    return all((out / "images" / record[key]).is_file() for key in ("file_name", "height_file"))


def coco_split(records: list[dict[str, Any]], info: dict[str, Any]) -> dict[str, Any]:
    """The COCO dictionary of one split from its scene records."""
    images, annotations = [], []
    for record in sorted(records, key=lambda r: r["index"]):
        image_id = record["index"] + 1
        images.append({"id": image_id, "file_name": record["file_name"],
                       "height_file": record["height_file"], "width": record["width"],
                       "height": record["height"], "scene_seed": record["scene_seed"],
                       "bags": record["bags"], "resamples": record["resamples"]})
        for ann in record["annotations"]:
            annotations.append({"id": len(annotations) + 1, "image_id": image_id, **ann})
    return {"info": info, "images": images, "annotations": annotations,
            "categories": [CATEGORY]}


def _close_worker() -> None:
    _worker.pop("sim").close()


def _run_tasks(tasks: list[SceneTask], config: SceneConfig, out: Path, workers: int,
               backend: Backend) -> Iterator[dict[str, Any]]:
    return ordered_map(_make_scene, tasks, _init_worker, (config, out), workers,
                       backend, cleanup=_close_worker)


def generate(out: Path, scenes: int, split_text: str | None, seed: int, config: SceneConfig,
             workers: int = 1, progress: bool = True, backend: Backend = LOCAL
             ) -> dict[str, Path]:
    """Make (or finish) a data set; returns the annotation file of each split."""
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    backend.validate()
    if seed < 0:
        raise UsageError(f"--seed must be non-negative, got {seed}")
    split = parse_split(split_text, scenes)
    request = json.loads(json.dumps({"version": __version__, "seed": seed, "splits": split,
                                     "scene_config": config.to_dict()}))  # as stored: lists
    out = Path(out)
    claim_folder(out, "generate.json", request, "data set folder",
                 subfolders=("annotations", *(f"images/{name}" for name in split)))
    log = out / "progress.jsonl"
    done = {index: record for index, record in read_progress(log).items()
            if images_in_place(record, out)}
    tasks = plan_tasks(split, seed)
    todo = [t for t in tasks if t.index not in done]
    with open(log, "a") as handle, tqdm(total=len(tasks), initial=len(tasks) - len(todo),
                                        unit="scene", disable=not progress) as bar:
        for record in _run_tasks(todo, config, out, workers, backend):
            handle.write(json.dumps(record) + "\n")
            handle.flush()
            done[record["index"]] = record
            bar.update()
    resamples: dict[str, int] = {}
    for record in done.values():
        for reason, count in record["resamples"].items():
            resamples[reason] = resamples.get(reason, 0) + count
    info = {**request, "description": "picksim tote scenes", "height_scale_m": HEIGHT_SCALE,
            "pixel_size_m": config.pixel_size, "resamples": resamples}
    paths = {}
    for name in split:
        records = [r for r in done.values() if r["split"] == name]
        path = out / "annotations" / f"{name}.json"
        write_atomic(path, json.dumps(coco_split(records, {**info, "split": name})).encode())
        paths[name] = path
    return paths
