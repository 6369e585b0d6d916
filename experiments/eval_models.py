"""The data-set evaluation of the shipped weights, written down as a result.

    python experiments/eval_models.py [--data data/main] [--split val] [--out runs/eval]
        [--samples 16] [--threads T]

Runs `picksim eval` for the oracle, MaskRCNN and Latent-MaskRCNN (all three modes and the
p sweep) into one folder (cached model outputs are reused), then writes
experiments/results/eval_<split>.json (metrics.json with the command, commit and machine)
and eval_<split>.md (the tables), and copies the plots to docs/img/eval_*.png.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))

from provenance import ROOT, provenance  # noqa: E402

from segmentation.eval_figures import write_report  # noqa: E402
from segmentation.evaluate import evaluate  # noqa: E402

WEIGHTS = ROOT / "assets" / "weights"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", default="data/main")
    parser.add_argument("--split", default="val")
    parser.add_argument("--out", default="runs/eval")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--threads", type=int, default=torch.get_num_threads())
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    out, data = Path(args.out), Path(args.data)
    out.mkdir(parents=True, exist_ok=True)
    evaluate(data, args.split, "oracle", out)
    evaluate(data, args.split, "maskrcnn", out, WEIGHTS / "maskrcnn.pt")
    doc = evaluate(data, args.split, "latent", out, WEIGHTS / "latent.pt",
                   samples=args.samples)
    text, figures = write_report(doc, out)
    info = provenance()
    results = ROOT / "experiments" / "results"
    (results / f"eval_{args.split}.json").write_text(
        json.dumps({**info, "threads": args.threads, **doc}, indent=2) + "\n")
    images = doc["timing"]["oracle"]["images"]
    (results / f"eval_{args.split}.md").write_text(
        f"# Data-set evaluation of the shipped weights ({args.split}, {images} images)\n\n"
        f"`{info['command']}` at `{info['commit']}` ({info['machine']}, "
        f"{args.threads} torch threads)\n\n{text}")
    for figure in figures:
        shutil.copy(figure, ROOT / "docs" / "img" / f"eval_{figure.name}")
    print(text)


if __name__ == "__main__":
    main()
