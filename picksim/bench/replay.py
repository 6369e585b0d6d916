"""Re-simulate one recorded attempt, check it ends the same way, and draw it.

An attempt follows from its run's settings, its episode's seed and the grasps recorded
before it in that episode; replaying those grasps rebuilds the tote it saw.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np

from picksim.bench.env import TotePickEnv
from picksim.bench.figures import draw_footprint, overlay_instances
from picksim.bench.harness import episode_seed
from picksim.bench.policy import grasp_action
from picksim.bench.registry import make_segmenter, resolve
from picksim.bench.results import read_records
from picksim.bench.runspec import RunSpec
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.robot.cell import CellConfig, split_stored_scene
from picksim.robot.gripper import Grasp
from picksim.robot.seal import Leaks
from picksim.sim.observation import Observation
from segmentation.metrics import label_map
from segmentation.prediction import Prediction

COMPARED = ("outcome", "lifted", "sealed_cups", "failure")
SCALE = 2


@dataclass
class Replayed:
    """What re-simulating one attempt showed."""

    index: int
    record: dict[str, Any]
    before: Observation
    prediction: Prediction
    grasp: Grasp | None
    outcome: dict[str, Any]
    differences: list[str] = field(default_factory=list)

    @property
    def matches(self) -> bool:
        return not self.differences


class RunSettings(NamedTuple):
    """What a run folder was made with, and its finished records."""

    spec: RunSpec
    scene: SceneConfig
    cell: CellConfig
    records: list[dict[str, Any]]

    def env(self) -> TotePickEnv:
        """An env on the run's tote and cell."""
        return TotePickEnv(self.scene, self.cell)


def load_run_settings(folder: Path) -> RunSettings:
    """A run folder's spec, scene and cell configs, and finished records. A run made before
    the cell was stored (protocol 2.3 and older) ran the cell of then: the protocol's
    limits, no leaks but the creases its scene config named."""
    try:
        config = json.loads((Path(folder) / "run.json").read_text())
        spec = RunSpec.from_dict(config["run"])
        scene_dict, moved = split_stored_scene(config["scene"])
        scene = SceneConfig.from_dict(scene_dict)
        cell = (CellConfig.from_dict(config["cell"]) if "cell" in config
                else CellConfig(leaks=Leaks(film_crease_density=moved.get(
                    "film_crease_density", 0.0), edge_leak_length=0.0)))
    except (OSError, json.JSONDecodeError, KeyError, TypeError, AttributeError):
        raise UsageError(f"{folder} has no readable run.json; is it a picksim run?") from None
    records, _ = read_records(Path(folder) / "records.jsonl")
    return RunSettings(spec, scene, cell, records)


def _grasp(record: dict[str, Any]) -> Grasp | None:
    g = record["grasp"]
    return None if g is None else Grasp(**{**g, "cups": tuple(g["cups"])})


def replay(folder: Path, index: int, env: TotePickEnv | None = None) -> Replayed:
    """Re-simulate attempt `index` (0-based, in record order) of a run."""
    settings = load_run_settings(folder)
    spec, records = settings.spec, settings.records
    if resolve(spec.model).plans:
        raise UsageError(f"replay draws the masks a grasp was planned on, and --model "
                         f"{spec.model} plans without masks")
    if not 0 <= index < len(records):
        raise UsageError(f"--attempt must lie in 0..{len(records) - 1}, got {index}")
    record = records[index]
    earlier = sorted((r for r in records if r["episode"] == record["episode"]
                      and r["step"] < record["step"]), key=lambda r: r["step"])
    env = env or settings.env()
    env.reset(seed=episode_seed(spec.seed, record["episode"]))
    for r in earlier:
        env.step(grasp_action(_grasp(r)))
    before = env.observation
    prediction = make_segmenter(spec).predict(before)
    grasp = _grasp(record)
    _, _, _, _, info = env.step(grasp_action(grasp))
    outcome = info["outcome"]
    differences = [f"{key}: recorded {record[key]!r}, replayed {outcome[key]!r}"
                   for key in COMPARED if _plain(record[key]) != _plain(outcome[key])]
    return Replayed(index=index, record=record, before=before, prediction=prediction,
                    grasp=grasp, outcome=outcome, differences=differences)


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple | list) else value


def _panel(image: np.ndarray, title: str) -> np.ndarray:
    big = cv2.resize(image, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)
    header = np.full((28, big.shape[1], 3), 255, np.uint8)
    cv2.putText(header, title, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1,
                cv2.LINE_AA)
    return np.concatenate([header, big])


def attempt_picture(replayed: Replayed) -> np.ndarray:
    """Four panels in one RGB image: the grasp on the colour view, the ground truth, the
    predicted masks (the chosen one outlined), and which bags came up; for a latent model
    a second row shows the first four of the samples the masks were merged from."""
    obs = replayed.before
    record = replayed.record
    grasp_view = cv2.resize(obs.color, None, fx=SCALE, fy=SCALE, interpolation=cv2.INTER_NEAREST)
    if replayed.grasp is not None:
        draw_footprint(grasp_view, obs.grid, replayed.grasp, record["cups"], SCALE)
    header = np.full((28, grasp_view.shape[1], 3), 255, np.uint8)
    cv2.putText(header, f"grasp: {record['sealed_cups']} of "
                f"{sum(c['open'] for c in record['cups'])} open cups sealed", (6, 20),
                cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
    panels = [np.concatenate([header, grasp_view]),
              _panel(overlay_instances(obs.color, obs.instances), "ground truth")]
    predicted = overlay_instances(obs.color, label_map(replayed.prediction.masks))
    if replayed.grasp is not None and 0 <= replayed.grasp.mask < len(replayed.prediction.masks):
        chosen = replayed.prediction.masks[replayed.grasp.mask].astype(np.uint8)
        contours, _ = cv2.findContours(chosen, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(predicted, contours, -1, (255, 0, 255), 1)
    panels.append(_panel(predicted, f"predicted: {len(replayed.prediction.masks)} masks"))
    lifted = np.isin(obs.instances, record["lifted"])
    came_up = obs.color.copy()
    came_up[lifted] = (0.4 * came_up[lifted] + 0.6 * np.array([230, 30, 30])).astype(np.uint8)
    verdict = record["outcome"] + (f" ({record['failure']})" if record["failure"] else "")
    panels.append(_panel(came_up, f"lifted (red): {verdict}"))
    picture = np.concatenate(panels, axis=1)
    samples = replayed.prediction.samples
    if not samples:
        return picture
    row = [_panel(overlay_instances(obs.color, label_map(s.masks)),
                  f"sample {i + 1} of {len(samples)}: {len(s.masks)} masks")
           for i, s in enumerate(samples[:len(panels)])]
    row += [np.full_like(panels[0], 255)] * (len(panels) - len(row))
    return np.concatenate([picture, np.concatenate(row, axis=1)], axis=0)


def write_png(path: Path, rgb: np.ndarray) -> None:
    ok, buffer = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    path.write_bytes(buffer.tobytes())

