"""The test-time counts of a torchvision Mask R-CNN (detections kept, RPN proposals before
and after NMS), and the shipped `latent` and `maskrcnn-matched` at the reference
implementation's counts (100 detections, 1000 proposals) instead of ours (50, 300): the
same weights and the same samples' seeds, so a robot run of them beside the named runs
says what the counts do on the robot. picksim plug-ins, run from experiments/:

    cd experiments && picksim run --model lab.counts:latent_reference_counts --p 0.9
    cd experiments && picksim run --model lab.counts:maskrcnn_matched_reference_counts

or as the lab's runs of `robot_table.py` (`RUNS`).
"""

from __future__ import annotations

from typing import Any

from segmentation.maskrcnn import ModelConfig

# (detections kept, RPN proposals before NMS, after NMS) at test time.
_DEFAULT = ModelConfig()
OURS = (_DEFAULT.detections, _DEFAULT.rpn_pre_nms_test, _DEFAULT.rpn_post_nms_test)  # the zoo's
REFERENCE = (100, 1000, 1000)  # the reference implementation's (torchvision's defaults)

# robot_table.py's lab runs: name -> `RunSpec` fields, as picksim.protocol.NAMED_RUNS.
RUNS: dict[str, dict[str, Any]] = {
    "latent-p0.9-reference-counts": {"model": "lab.counts:latent_reference_counts",
                                     "mode": "confidence", "p": 0.9},
    "maskrcnn-matched-reference-counts": {"model": "lab.counts:maskrcnn_matched_reference_counts"},
}


def set_counts(model: Any, detections: int, pre_nms: int, post_nms: int) -> None:
    """Set a torchvision Mask R-CNN's test-time counts in place. torchvision has no public
    setter for the RPN's: its `_pre_nms_top_n` / `_post_nms_top_n` dicts hold them."""
    model.rpn._pre_nms_top_n["testing"] = pre_nms
    model.rpn._post_nms_top_n["testing"] = post_nms
    model.roi_heads.detections_per_img = detections


def latent_reference_counts(spec: Any) -> Any:
    """`picksim run`'s factory: `--model latent`'s segmenter (its samples merged by its
    rule, seeded as the named model's are) at the reference's counts."""
    from picksim.bench.registry import latent_segmenter

    segmenter = latent_segmenter("latent", spec)
    set_counts(segmenter.model, *REFERENCE)
    return segmenter


def maskrcnn_matched_reference_counts(spec: Any) -> Any:
    """`picksim run`'s factory: `--model maskrcnn-matched`'s segmenter at the reference's
    counts."""
    from picksim.bench.registry import BUILTINS

    segmenter = BUILTINS["maskrcnn-matched"].build(spec)
    set_counts(segmenter.model, *REFERENCE)
    return segmenter
