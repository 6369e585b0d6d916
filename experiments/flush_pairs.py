"""How often the protocol's totes show what makes a merged mask a double pick: two touching
bags at the same height (a merge across a height step lifts only the top bag).

    python experiments/flush_pairs.py [--scenes 50] [--config FILE] [--name flush_pairs]

For every pair of touching bags on the visible surface (8-neighbour pixels) of which one
lies within the planner's 3 cm of the top-most bag, the step between their median heights
in the fused height map; for flush pairs (step under 10 mm) the depth of the seam: the
lower bag's median height less the median height within 2 px of the shared boundary.
The two compartments of a joined pack count as a pair too, a *seal*: one item that should
look as two flush bags do; their seams' depths are given apart, to compare the two looks.
Writes experiments/results/<name>.{json,md}.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import ndimage
from tqdm import tqdm

from picksim.bench.perturb import touching_pairs
from picksim.config import SceneConfig
from picksim.errors import run_script
from picksim.provenance import provenance, write_result
from picksim.robot.planner import PlannerConfig
from picksim.sim.bullet import BulletSim
from picksim.sim.compartments import compartment_labels
from picksim.sim.observation import Viewer
from picksim.sim.scene import build_scene

FLUSH = 0.010  # metres: a step under this the planner's height band and the bellows bridge


def pair_measures(instances: np.ndarray, height: np.ndarray, tolerance: float
                  ) -> list[tuple[int, int, float, float | None]]:
    """(a, b, height step, seam depth or None) of each touching pair near the top of one
    view."""
    medians = {int(i): float(np.median(height[instances == i]))
               for i in np.unique(instances) if i > 0}
    top = max(medians.values(), default=0.0)
    out = []
    for a, b in touching_pairs(instances):
        if max(medians[a], medians[b]) < top - tolerance:
            continue
        step = abs(medians[a] - medians[b])
        depth = None
        if step < FLUSH:
            mask_a, mask_b = instances == a, instances == b
            grow = np.ones((3, 3), bool)  # 8-neighbours, as the pairs were found
            seam = ((ndimage.binary_dilation(mask_a, grow) & mask_b)
                    | (ndimage.binary_dilation(mask_b, grow) & mask_a))
            near = ndimage.binary_dilation(seam, grow, iterations=2) & (instances > 0)
            depth = min(medians[a], medians[b]) - float(np.median(height[near]))
        out.append((a, b, step, depth))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenes", type=int, default=50)
    parser.add_argument("--config", help="JSON file of SceneConfig overrides")
    parser.add_argument("--name", default="flush_pairs")
    args = parser.parse_args()
    config = SceneConfig.load(args.config) if args.config else SceneConfig()
    tolerance = PlannerConfig().height_tolerance
    measures, seals = [], []
    viewer = Viewer.from_config(config)
    with BulletSim(config.time_step) as sim:
        for seed in tqdm(range(args.scenes), unit="scene"):
            scene = build_scene(sim, config, seed)
            observation = viewer.observe(scene, scene.noise_rng())
            parts, pack_of = compartment_labels(scene, observation.instances, viewer.grid)
            for a, b, step, depth in pair_measures(parts, observation.height, tolerance):
                is_seal = pack_of.get(a, a) == pack_of.get(b, b)
                (seals if is_seal else measures).append((step, depth))
    steps = np.array([s for s, _ in measures])
    depths = np.array([d for _, d in measures if d is not None])
    seal_depths = np.array([d for _, d in seals if d is not None])
    quartiles = lambda a: ((1000 * np.percentile(a, [25, 50, 75])).round(1).tolist()  # noqa: E731
                           if len(a) else None)
    result = {**provenance(), "scenes": args.scenes, "config": config.to_dict(),
              "pairs_near_top": len(steps), "flush_pairs": len(depths),
              "flush_share": float(np.mean(steps < FLUSH)),
              "step_mm_quartiles": quartiles(steps),
              "flush_seam_depth_mm_quartiles": quartiles(depths),
              "seals_near_top": len(seals), "flush_seals": len(seal_depths),
              "seal_depth_mm_quartiles": quartiles(seal_depths)}
    md = [f"# Touching pairs near the top of the tote ({args.scenes} scenes)", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}).", "",
          "| touching pairs within 3 cm of the top | flush (step < 10 mm) | height step, "
          "quartiles (mm) | seam depth of flush pairs, quartiles (mm) |",
          "|---|---|---|---|",
          f"| {len(steps)} | {len(depths)} ({100 * result['flush_share']:.0f} %) | "
          f"{result['step_mm_quartiles']} | {result['flush_seam_depth_mm_quartiles']} |", "",
          "| seals of joined packs near the top | flush | seam depth, quartiles (mm) |",
          "|---|---|---|",
          f"| {len(seals)} | {len(seal_depths)} | {result['seal_depth_mm_quartiles']} |", "",
          f"Of the flush seams, {len(seal_depths)} of {len(seal_depths) + len(depths)} are "
          "seals of one item."]
    write_result(args.name, result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "flush_pairs.py")
