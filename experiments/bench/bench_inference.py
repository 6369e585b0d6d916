"""Inference time of MaskRCNN and Latent-MaskRCNN on one 240 x 160 observation.

    python experiments/bench/bench_inference.py [--data data/a23] [--maskrcnn FILE] [--latent FILE]
        [--repeats 10] [--threads T] [--device cpu|cuda] [--json FILE]

Median wall time of repeated runs (after one warm-up) of the segmenters `picksim run`
uses, observation in and masks out: MaskRCNN (`maskrcnn_ms`), the latent model's prior
mean (`latent_mean_ms`), 16 prior samples plus confidence masks at p = 0.9
(`latent_k16_ms`), and post-processing alone on those 16 samples (`confidence_ms`,
`union_nms_ms`). Goals (issue 4): latent_k16_ms <= 3 x maskrcnn_ms,
post-processing <= 15 ms. `maskrcnn_gflop` and `latent_k16_gflop` count the work of one
run (torch's FLOP counter): their ratio is the time ratio at equal throughput, so it says
how far batching alone can go. Weights default to assets/weights/*.pt, else random
weights (said in the JSON). The observation is the data set's first val image; without a
data set, one protocol scene rendered with pybullet (seed 0); with neither, it says what it
needs and exits 2, so it also runs where only `segmentation` is installed. If a random
model yields no masks, post-processing is timed on the data set's ground
truth masks, jittered by -2..2 px per sample (also said in the JSON).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path
from segmentation.checkpoint import KINDS, load
from segmentation.data import DataError, ToteDataset
from segmentation.postprocess import confidence_masks, union_nms
from segmentation.prediction import SampleSet
from segmentation.segmenter import LatentSegmenter, MaskRCNNSegmenter

K, P = 16, 0.9
GOAL_RATIO, GOAL_POST_MS = 3.0, 15.0


def observation_and_truth(data: str) -> tuple[SimpleNamespace, np.ndarray, str]:
    """(observation with color and height, ground-truth masks (N, H, W), where it came from)."""
    try:
        image, target = ToteDataset(data, "val").load(0)
        return (SimpleNamespace(color=(image[:3] * 255).round().byte().permute(1, 2, 0).numpy(),
                                height=image[3].numpy()),
                target["masks"].numpy().astype(bool), f"{data} val image 0")
    except DataError:
        pass
    try:
        from picksim.config import SceneConfig
        from picksim.sim.bullet import BulletSim
        from picksim.sim.dataset import render_scene
    except ImportError:
        print(f"bench_inference: needs a data set at {data} (picksim generate --scenes 10 "
              f"--out {data}) or pybullet to render a scene", file=sys.stderr)
        sys.exit(2)
    with BulletSim(SceneConfig().time_step) as sim:
        observation, _ = render_scene(sim, SceneConfig(), 0)
    ids = [i for i in np.unique(observation.instances) if i > 0]
    masks = np.stack([observation.instances == i for i in ids])
    return observation, masks, "protocol scene, seed 0 (rendered, no data set)"


def model(kind: str, path: str | None, device: str) -> tuple[torch.nn.Module, str]:
    weights = Path(path) if path else WEIGHTS_DIR / f"{kind}.pt"
    if weights.exists():
        found, _, _ = load(weights, kind)
        source = repository_path(weights)
    else:
        torch.manual_seed(0)
        config_class, builder = KINDS[kind]
        found, source = builder(config_class()).eval(), "random weights"
    return found.to(device).eval(), source


def median_ms(work: Callable[[], object], repeats: int, device: str) -> float:
    work()  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        if device == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def gflop(work: Callable[[], object]) -> float:
    """Floating-point operations of one run (convolutions and matrix products; torch's
    counter leaves out RoIAlign and element-wise work), in units of 1e9."""
    counter = FlopCounterMode(display=False)
    with counter:
        work()
    return counter.get_total_flops() / 1e9


def jittered_truth(masks: np.ndarray, seed: int = 0) -> list[SampleSet]:
    rng = np.random.default_rng(seed)
    kernel = np.ones((3, 3), np.uint8)
    samples = []
    for _ in range(K):
        out = []
        for m in masks.astype(np.uint8):
            step = int(rng.integers(-2, 3))
            grow = cv2.dilate if step > 0 else cv2.erode
            out.append((grow(m, kernel, iterations=abs(step)) if step else m).astype(bool))
        samples.append(SampleSet(np.stack(out), rng.uniform(0.6, 1.0, len(out))))
    return samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/a23", help="data set; its first val image")
    parser.add_argument("--maskrcnn", help="MaskRCNN checkpoint")
    parser.add_argument("--latent", help="Latent-MaskRCNN checkpoint")
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    parser.add_argument("--json", default="experiments/results/bench_inference.json")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    observation, truth, observed = observation_and_truth(args.data)
    baseline, baseline_source = model("maskrcnn", args.maskrcnn, args.device)
    latent, latent_source = model("latent", args.latent, args.device)
    plain = MaskRCNNSegmenter(baseline)
    mean = LatentSegmenter(latent, "mean")
    confident = LatentSegmenter(latent, "confidence", P, K)
    result = {"maskrcnn_ms": median_ms(lambda: plain.predict(observation), args.repeats,
                                       args.device),
              "latent_mean_ms": median_ms(lambda: mean.predict(observation), args.repeats,
                                          args.device),
              "latent_k16_ms": median_ms(lambda: confident.predict(observation), args.repeats,
                                         args.device)}
    flops = {"maskrcnn_gflop": gflop(lambda: plain.predict(observation)),
             "latent_k16_gflop": gflop(lambda: confident.predict(observation))}
    samples = list(confident.predict(observation).samples)
    post_input = "the latent model's 16 samples"
    if sum(len(s.masks) for s in samples) == 0:
        samples = jittered_truth(truth)
        post_input = "ground truth jittered by -2..2 px (the model found nothing)"
    result["confidence_ms"] = median_ms(lambda: confidence_masks(samples, P), args.repeats, "cpu")
    result["union_nms_ms"] = median_ms(lambda: union_nms(samples), args.repeats, "cpu")
    result = {k: round(v, 2) for k, v in result.items()}
    ratio = result["latent_k16_ms"] / result["maskrcnn_ms"]
    flops = {k: round(v, 2) for k, v in flops.items()}
    out = {**provenance(), **result, **flops,
           "k16_over_maskrcnn_flops": round(flops["latent_k16_gflop"] / flops["maskrcnn_gflop"], 2),
           "threads": args.threads, "device": args.device,
           "gpu": torch.cuda.get_device_name() if args.device == "cuda" else None,
           "torch": torch.__version__, "repeats": args.repeats,
           "maskrcnn_weights": baseline_source, "latent_weights": latent_source,
           "observation": observed, "postprocess_input": post_input,
           "postprocess_masks": int(sum(len(s.masks) for s in samples)),
           "k16_over_maskrcnn": round(ratio, 2),
           "goals": {"k16_ratio_max": GOAL_RATIO, "postprocess_ms_max": GOAL_POST_MS},
           "meets_goals": {"k16_ratio": ratio <= GOAL_RATIO,
                           "confidence": result["confidence_ms"] <= GOAL_POST_MS,
                           "union_nms": result["union_nms_ms"] <= GOAL_POST_MS}}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    run_script(main, "bench_inference.py")
