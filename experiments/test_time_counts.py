"""What the test-time counts cost and buy: a model's mask AP and time per image with this
project's counts (50 detections kept, 300 RPN proposals before and after NMS) against the
reference implementation's (100 and 1000).

    python experiments/test_time_counts.py [--models latent maskrcnn-matched] [--data data/a23]
        [--split val] [--images 100] [--threads 1] [--name test_time_counts]

Each shipped model by name (a latent's prior mean: one pass, as the AP of the training
curve) on the first `images` scenes of the split, once per setting, the counts set on the
loaded model (torchvision's `rpn._pre_nms_top_n`, `rpn._post_nms_top_n` and
`roi_heads.detections_per_img`: `lab.counts`), nothing else changed. The robot's double
picks under the reference's counts are `robot_table.py`'s lab runs (`lab.counts.RUNS`).
Writes experiments/results/<name>.{json,md}.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import torch
from lab.counts import OURS, REFERENCE, set_counts
from lab.inputs import DATA_SET, open_data_set
from training_curve import Scenes

from picksim.bench.registry import BUILTINS
from picksim.errors import UsageError, run_script
from picksim.provenance import provenance, write_result
from picksim.threads import set_torch_threads
from segmentation.checkpoint import load
from segmentation.zoo import zoo

SETTINGS = (("ours", *OURS), ("reference", *REFERENCE))  # (name, counts)


def measure(model: torch.nn.Module, scenes: Scenes) -> dict[str, Any]:
    """AP of one pass over the AP scenes, and the seconds it took per image."""
    start = time.perf_counter()
    ap = scenes.mask_ap(model)
    return {"ap": ap, "seconds_per_image": (time.perf_counter() - start) / scenes.ap_count}


def markdown(result: dict[str, Any]) -> str:
    lines = ["# Test-time counts: ours (50 detections, 300 proposals) against the reference's "
             "(100, 1000)", "", f"`{result['command']}` at `{result['commit']}` "
             f"({result['machine']}); {result['images']} {result['split']} scenes, one pass "
             "(a latent's prior mean), one torch thread.", "",
             "| model | counts | detections | proposals | mask AP | s per image |",
             "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['model']} | {r['setting']} | {r['detections']} | {r['proposals']} "
                     f"| {r['ap']:.3f} | {r['seconds_per_image']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--models", nargs="+", default=["latent", "maskrcnn-matched"])
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--images", type=int, default=100)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--name", default="test_time_counts")
    args = parser.parse_args()
    unknown = [m for m in args.models if m not in zoo() or zoo()[m].kind == "grasp_fcn"]
    if unknown:
        raise UsageError(f"--models {', '.join(unknown)}: not a shipped segmenter (known: "
                         f"{', '.join(n for n, e in zoo().items() if e.kind != 'grasp_fcn')})")
    if args.images < 1:
        raise UsageError(f"--images must be at least 1, got {args.images}")
    set_torch_threads(args.threads)
    scenes = Scenes(open_data_set(args.data, args.split), 0, args.images)
    rows = []
    for name in args.models:
        model = load(BUILTINS[name].weights_path(None), zoo()[name].kind)[0]
        for setting, detections, pre_nms, post_nms in SETTINGS:
            set_counts(model, detections, pre_nms, post_nms)
            rows.append({"model": name, "setting": setting, "detections": detections,
                         "proposals": post_nms, **measure(model, scenes)})
            print(f"{name} {setting}: AP {rows[-1]['ap']:.3f}, "
                  f"{rows[-1]['seconds_per_image']:.2f} s an image")
    result = {**provenance(), "split": args.split, "images": scenes.ap_count, "rows": rows}
    write_result(args.name, result, markdown(result))


if __name__ == "__main__":
    run_script(main, "test_time_counts")
