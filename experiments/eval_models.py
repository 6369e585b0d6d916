"""The data-set evaluation of the shipped weights, written down as a result.

    python experiments/eval_models.py [--data data/a23] [--split val] [--out runs/eval]
        [--samples 16] [--threads T] [--name eval_val]

Runs `picksim eval` for the oracle, MaskRCNN and Latent-MaskRCNN (`--model latent`, the
reference form, its samples merged by the reference's constants; all three modes and the
p sweep) into one folder (cached model outputs are reused), and for the matched MaskRCNN
(`--model maskrcnn-matched`: latent's steps and optimiser without the latent parts) into
its subfolder OUT/maskrcnn-matched (one folder holds one MaskRCNN row); then writes
experiments/results/<name>.json (metrics.json with the command, commit and machine; the
matched model's under "matched") and <name>.md (the tables, the matched model's after),
and copies the plots beside them, experiments/results/<name>_*.png (the default name
eval_<split> writes eval_<split>_*.png).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import torch
from lab.inputs import DATA_SET, open_data_set

from picksim.bench.registry import WEIGHTS_DIR, latent_rule
from picksim.errors import run_script
from picksim.provenance import RESULTS, provenance, write_result
from picksim.robot.gripper import CUP_RADIUS
from segmentation.eval_figures import write_report
from segmentation.evaluate import evaluate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--split", default="val")
    parser.add_argument("--out", default="runs/eval")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    parser.add_argument("--name", help="result file name (default eval_<split>)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    open_data_set(args.data, args.split)  # present and well-formed, or exit 2
    out, data = Path(args.out), Path(args.data)
    out.mkdir(parents=True, exist_ok=True)
    evaluate(data, args.split, "oracle", out, cup_radius_m=CUP_RADIUS)
    evaluate(data, args.split, "maskrcnn", out, WEIGHTS_DIR / "maskrcnn.pt",
             cup_radius_m=CUP_RADIUS)
    doc = evaluate(data, args.split, "latent", out, WEIGHTS_DIR / "latent.pt",
                   samples=args.samples, cup_radius_m=CUP_RADIUS, rule=latent_rule("latent"))
    matched_out = out / "maskrcnn-matched"
    matched_out.mkdir(exist_ok=True)
    matched = evaluate(data, args.split, "maskrcnn", matched_out,
                       WEIGHTS_DIR / "maskrcnn_matched.pt", cup_radius_m=CUP_RADIUS)
    text, figures = write_report(doc, out)
    matched_text = write_report(matched, matched_out)[0]
    info = provenance()
    name = args.name or f"eval_{args.split}"
    images = doc["timing"]["oracle"]["images"]
    write_result(name, {**info, "threads": args.threads, **doc, "matched": matched},
                 f"# Data-set evaluation of the shipped weights ({args.split}, {images} images)"
                 f"\n\n`{info['command']}` at `{info['commit']}` ({info['machine']}, "
                 f"{args.threads} torch threads)\n\n{text}\n"
                 f"## The matched MaskRCNN (maskrcnn_matched.pt)\n\n{matched_text}")
    for figure in figures:
        prefix = "eval" if args.name is None else name
        shutil.copy(figure, RESULTS / f"{prefix}_{figure.name}")


if __name__ == "__main__":
    run_script(main, "eval_models.py")
