"""Scene generation speed: settle + render + fuse + write, with 1 and 2 worker processes.

    python experiments/bench/bench_scene.py [--scenes 40]
        [--json experiments/results/bench_scene.json]

Goal (issue 2): a 5000-scene data set in at most 20 minutes on a 2-core machine.
Also where one scene's time goes (one process, `--phase-scenes` scenes): PyBullet steps
while settling, the rest of building the scene (meshes, textures, bodies), observing
(2 camera renders + back-projection + fusion), and PNG + RLE encoding.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.provenance import provenance
from picksim.sim.bullet import BulletSim
from picksim.sim.camera import camera_rig
from picksim.sim.dataset import (
    encode_png,
    generate,
    height_to_png,
    instance_annotations,
    scene_seed,
)
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import observe
from picksim.sim.scene import build_scene

GOAL_SCENES, GOAL_MINUTES = 5000, 20.0


def phases(config: SceneConfig, scenes: int) -> dict[str, float]:
    """Mean seconds per scene of each phase, in this process."""
    sim = BulletSim(config.time_step)
    stepping = 0.0
    step = sim.step

    def timed_step(n: int = 1) -> None:
        nonlocal stepping
        start = time.perf_counter()
        step(n)
        stepping += time.perf_counter() - start

    sim.step = timed_step  # type: ignore[method-assign]
    cameras, grid = camera_rig(config), TopDownGrid.from_config(config)
    total = {"build_s": 0.0, "observe_s": 0.0, "encode_s": 0.0}
    for index in range(scenes):
        start = time.perf_counter()
        scene = build_scene(sim, config, scene_seed(1, index))
        built = time.perf_counter()
        view = observe(sim, cameras, grid, scene.instance_of_body, scene.noise_rng())
        observed = time.perf_counter()
        encode_png(view.color), encode_png(height_to_png(view.height))
        instance_annotations(view.instances)
        total["build_s"] += built - start
        total["observe_s"] += observed - built
        total["encode_s"] += time.perf_counter() - observed
    sim.close()
    out = {"settle_steps_s": stepping / scenes,
           "build_other_s": (total["build_s"] - stepping) / scenes,
           "observe_s": total["observe_s"] / scenes, "encode_s": total["encode_s"] / scenes}
    return {k: round(v, 4) for k, v in out.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--phase-scenes", type=int, default=30)
    parser.add_argument("--json", default="experiments/results/bench_scene.json")
    args = parser.parse_args()
    config = SceneConfig()
    split = phases(config, args.phase_scenes)
    print(split)
    runs = []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            generate(Path(tmp), args.scenes, None, seed=0, config=config, workers=workers,
                     progress=False)
            wall = time.perf_counter() - start
            records = [json.loads(line) for line in
                       (Path(tmp) / "progress.jsonl").read_text().splitlines()]
        rate = args.scenes / wall
        runs.append({"workers": workers, "scenes": args.scenes, "wall_s": round(wall, 2),
                     "scenes_per_s": round(rate, 3),
                     "minutes_for_5000": round(GOAL_SCENES / rate / 60, 1),
                     "mean_bags": round(sum(r["bags"] for r in records) / len(records), 2),
                     "resampled_drops": sum(sum(r["resamples"].values()) for r in records)})
        print(runs[-1])
    result = {**provenance(), "goal": f"{GOAL_SCENES} scenes in <= {GOAL_MINUTES} min",
              "meets_goal": runs[-1]["minutes_for_5000"] <= GOAL_MINUTES, "runs": runs,
              "seconds_per_scene_one_process": split}
    out = Path(args.json)
    out.write_text(json.dumps(result, indent=2) + "\n")
    lines = ["# Scene generation speed", "", f"`{result['command']}` at `{result['commit']}`",
             f"({result['machine']})", "",
             "| workers | scenes | wall (s) | scenes/s | min for 5000 | mean bags |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {r['workers']} | {r['scenes']} | {r['wall_s']} | {r['scenes_per_s']} | "
              f"{r['minutes_for_5000']} | {r['mean_bags']} |" for r in runs]
    lines += ["", f"One process, {args.phase_scenes} scenes, seconds per scene:", "",
              "| " + " | ".join(split) + " |", "|" + "---|" * len(split),
              "| " + " | ".join(str(v) for v in split.values()) + " |"]
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    run_script(main, "bench_scene.py")
