"""The shipped reference-form latent (`--model latent`) with its samples merged by the text's
rule (scores >= 0.5, ceil(p K)) instead of the reference implementation's (0.1, int(p K)):
the same model and the same samples, so a run of it beside `--model latent` says what the
sample rule does on the robot apart from what the model learned. A picksim plug-in, run
from experiments/:

    cd experiments && picksim run --model lab.rules:latent_text_rule --p 0.9 --grasps 1000
"""

from __future__ import annotations

from typing import Any


def latent_text_rule(spec: Any) -> Any:
    """`picksim run`'s factory: `--model latent`'s segmenter (latent.pt, or --weights of its
    form) under the text's rule, its samples seeded as the named model's are."""
    from picksim.bench.registry import latent_segmenter
    from segmentation.inference import TEXT_RULE

    return latent_segmenter("latent", spec, rule=TEXT_RULE)
