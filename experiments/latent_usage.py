"""Does the decoder use z? MaskRCNN losses of a latent model on validation scenes when it
decodes the image's own posterior mean, another image's posterior mean, or the prior mean;
for a spatial z also how well the prior predicts the posterior per dimension, at seam
cells and elsewhere (`prior_fit`: can inference give the code the decoder reads?).

    python experiments/latent_usage.py [--weights assets/weights/latent_conv.pt] [--data data/a23]
        [--images 32] [--json experiments/results/latent_usage.json]

The measurement itself is segmentation/usage.py (the trainer logs it at every latent
check too).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lab.inputs import DATA_SET, open_data_set, open_model

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import run_script
from picksim.provenance import provenance, repository_path
from segmentation.latent_spatial import SpatialEncoder
from segmentation.usage import posterior_usage, prior_fit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--weights", default=str(WEIGHTS_DIR / "latent_conv.pt"))
    parser.add_argument("--data", default=DATA_SET)
    parser.add_argument("--images", type=int, default=32)
    parser.add_argument("--json", default="experiments/results/latent_usage.json")
    args = parser.parse_args()
    model = open_model(args.weights, "latent")
    dataset = open_data_set(args.data, "val")
    result = {**provenance(), "weights": repository_path(args.weights),
              **posterior_usage(model, dataset, args.images)}
    if isinstance(model.encoder, SpatialEncoder):
        result["prior_fit"] = prior_fit(model, dataset, args.images)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    run_script(main, "latent_usage.py")
