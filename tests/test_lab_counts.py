"""experiments/lab/counts.py: the lab runs at the reference's test-time counts are the named
models' weights and samples with only the counts changed, and robot_table.py runs them."""

from lab import counts

from picksim.bench.harness import RunSpec
from picksim.bench.registry import BUILTINS, make_segmenter


def model_counts(model):
    return (model.roi_heads.detections_per_img, model.rpn._pre_nms_top_n["testing"],
            model.rpn._post_nms_top_n["testing"])


def test_ours_are_the_zoos_counts_and_the_reference_is_100_and_1000():
    assert model_counts(BUILTINS["maskrcnn-matched"].build(RunSpec(model="maskrcnn-matched"))
                        .model) == counts.OURS
    assert counts.REFERENCE == (100, 1000, 1000)


def test_the_lab_runs_change_the_counts_and_nothing_else():
    named = BUILTINS["latent"].build(RunSpec(model="latent", seed=3))
    lab = counts.latent_reference_counts(RunSpec(model="lab.counts:latent_reference_counts",
                                                 seed=3))
    assert model_counts(named.model) == counts.OURS
    assert model_counts(lab.model) == counts.REFERENCE
    assert (lab.rule, lab.seed, lab.k, lab.p, lab.mode) == (named.rule, named.seed, named.k,
                                                             named.p, named.mode)
    assert all(a.equal(b) for a, b in zip(named.model.state_dict().values(),
                                          lab.model.state_dict().values(), strict=True))
    matched = counts.maskrcnn_matched_reference_counts(
        RunSpec(model="lab.counts:maskrcnn_matched_reference_counts"))
    assert model_counts(matched.model) == counts.REFERENCE


def test_every_lab_run_builds_through_the_runs_code_at_the_reference_counts():
    for fields in counts.RUNS.values():
        built = make_segmenter(RunSpec.from_fields(**fields), threads=1)
        assert model_counts(built.model) == counts.REFERENCE
