import dataclasses
import itertools
import json
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from picksim.bench import registry
from picksim.bench.perturb import PerturbedOracle
from picksim.bench.regress import FixedSet, judge, read_baseline, regress
from picksim.bench.stats import detectable_rate, fisher_power
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.protocol import PROTOCOL_VERSION
from picksim.robot.planner import GraspPlanner


def counts(double, attempts, cups):
    return {"double_picks": double, "attempts": attempts, "mean_sealed_cups": cups}


def test_a_significant_rise_in_double_picks_fails_and_an_equal_count_passes():
    assert judge("m", counts(1, 400, 7.9), counts(12, 400, 7.9)).verdict == "more double picks"
    same = judge("m", counts(3, 400, 7.9), counts(3, 400, 7.9))
    assert same.verdict == "pass" and same.p_value > 0.5
    assert judge("m", counts(3, 400, 7.9), counts(0, 400, 7.9)).p_value == 1.0
    # 1 -> 3 in 400 is noise, not a regression
    assert judge("m", counts(1, 400, 7.9), counts(3, 400, 7.9)).verdict == "pass"


def test_a_drop_of_sealed_cups_beyond_the_margin_fails():
    assert judge("m", counts(2, 400, 7.9), counts(2, 400, 7.61)).verdict == "pass"
    assert judge("m", counts(2, 400, 7.9), counts(2, 400, 7.59)).verdict == "fewer sealed cups"
    both = judge("m", counts(0, 400, 7.9), counts(20, 400, 7.0))
    assert both.failed and both.verdict == "more double picks, fewer sealed cups"


def test_fisher_power_is_the_exact_rejection_probability():
    base_rate, new_rate, n, alpha = 0.1, 0.3, 20, 0.05
    exact = 0.0
    for x0, x1 in itertools.product(range(n + 1), repeat=2):
        p = stats.fisher_exact([[x1, n - x1], [x0, n - x0]], alternative="greater").pvalue
        if p <= alpha:
            exact += stats.binom.pmf(x0, n, base_rate) * stats.binom.pmf(x1, n, new_rate)
    assert fisher_power(base_rate, new_rate, n, n, alpha) == pytest.approx(exact, abs=1e-9)


def test_power_rises_with_the_new_rate_and_the_detectable_rate_has_80_percent():
    powers = [fisher_power(0.01, r, 200, 200) for r in (0.01, 0.03, 0.06, 0.1)]
    assert powers[0] <= 0.05 and all(np.diff(powers) > 0)
    rate = detectable_rate(0.01, 200)
    assert fisher_power(0.01, rate, 200, 200) >= 0.8 > fisher_power(0.01, rate - 0.002, 200, 200)


def write(path, doc):
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("doc, words", [
    (None, "no baseline at"),
    ("not json", "not a readable JSON"),
    ({"models": {}}, "malformed"),
    ({"protocol": "1.0", "set": {}, "models": {}}, "made under protocol 1.0"),
    ({"protocol": PROTOCOL_VERSION, "set": {"seed": 0}, "models": {}},
     "its set needs seed, grasps"),
    ({"protocol": PROTOCOL_VERSION, "set": {"seed": 0, "grasps": 9, "scene": {}},
      "models": {"m": {"spec": {}}}}, "lacks its spec or counts"),
])
def test_a_bad_baseline_is_a_usage_error(tmp_path, doc, words):
    path = tmp_path / "b.json"
    if isinstance(doc, str):
        path.write_text(doc)
    elif doc is not None:
        write(path, doc)
    with pytest.raises(UsageError, match=words):
        read_baseline(path)


# Totes of 12-14 of the protocol's bags, which cannot all hold the whole footprint: enough
# touching pairs that merging them all shows in 80 attempts. (On protocol 2.1's larger
# bags a merged mask's best placement stayed on one bag, and a merging model did no harm
# that 80 attempts could show: issue 12's note.)
SET = FixedSet(seed=3, grasps=80, scene=SceneConfig(bags_min=12, bags_max=14))


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    """An oracle baseline on a small fixed set, made by --update."""
    folder = tmp_path_factory.mktemp("regress")
    path = folder / "dpr.json"
    regress(path, folder / "runs", update=True, models=["oracle"], workers=2, progress=False,
            new_set=SET)
    return path


@pytest.mark.slow
def test_an_unchanged_model_passes_with_its_exact_counts(baseline, tmp_path):
    doc = json.loads(baseline.read_text())
    assert doc["set"]["seed"] == 3 and doc["models"]["oracle"]["attempts"] >= 80
    assert doc["models"]["oracle"]["detectable_dpr"] > doc["models"]["oracle"]["dpr"]
    verdicts, report = regress(baseline, tmp_path, workers=1, progress=False)
    (v,) = verdicts
    assert v.verdict == "pass" and (v.double, v.attempts) == (v.base_double, v.base_attempts)
    assert report["passed"] and json.loads((tmp_path / "regress.json").read_text()) == report


@pytest.mark.slow
def test_a_segmenter_that_merges_every_touching_pair_is_caught(baseline, tmp_path,
                                                               monkeypatch):
    merging = dataclasses.replace(registry.BUILTINS["oracle"],
                                  build=lambda spec: PerturbedOracle("merge", 1.0, 2, spec.seed))
    monkeypatch.setitem(registry.BUILTINS, "oracle", merging)
    (v,), report = regress(baseline, tmp_path, workers=1, progress=False)
    assert "more double picks" in v.verdict and v.p_value < 0.05 and not report["passed"]


@pytest.mark.slow
def test_a_planner_that_opens_every_cup_between_two_masks_is_caught(baseline, tmp_path,
                                                                    monkeypatch):
    """Opening every cup of the planned footprint alone is no regression on these totes
    (measured: 0 double picks in 121 oracle attempts, the footprint stays on one bag and the
    extra cups straddle its edge or lie out of reach), so the planted planner also ignores
    where the mask is: footprint between the planned mask and its nearest neighbour."""
    plan = GraspPlanner.plan

    def between_masks(self, observation, prediction, avoid=()):
        grasp = plan(self, observation, prediction, avoid)
        if grasp is None or len(prediction.masks) < 2:
            return grasp
        centres = np.array([np.argwhere(m).mean(axis=0) for m in prediction.masks])
        gaps = np.linalg.norm(centres - centres[grasp.mask], axis=1)
        gaps[grasp.mask] = np.inf
        row, col = (centres[grasp.mask] + centres[int(np.argmin(gaps))]) / 2
        x, y = observation.grid.pixel_to_tote(np.array(row), np.array(col))
        return dataclasses.replace(grasp, x=float(x), y=float(y), yaw=0.0, cups=(True,) * 9)
    monkeypatch.setattr(GraspPlanner, "plan", between_masks)
    (v,), _ = regress(baseline, tmp_path, workers=1, progress=False)
    assert "more double picks" in v.verdict and v.p_value < 0.05


@pytest.mark.slow
def test_the_command_exits_1_on_a_regression_and_keeps_the_baseline(baseline, tmp_path):
    doc = json.loads(baseline.read_text())
    doc["models"]["oracle"].update(double_picks=0, mean_sealed_cups=9.0)  # better than real
    planted = write(tmp_path / "planted.json", doc)
    before = planted.read_bytes()
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "regress", "--baseline",
                             str(planted), "--out", str(tmp_path / "runs"), "--workers", "2"],
                            capture_output=True, text=True)
    assert result.returncode == 1, result.stderr
    assert "FEWER SEALED CUPS" in result.stdout and "regression in oracle" in result.stdout
    assert planted.read_bytes() == before


def test_models_need_update_and_only_must_name_baseline_models(tmp_path):
    baseline = write(tmp_path / "b.json", {"protocol": PROTOCOL_VERSION, "set": {
        "seed": 0, "grasps": 10, "scene": {}}, "models": {
        "oracle": {"spec": {"model": "oracle"}, **counts(0, 10, 8.0)}}})
    with pytest.raises(UsageError, match="needs --update"):
        regress(baseline, tmp_path, models=["oracle"], progress=False)
    with pytest.raises(UsageError, match="not in the baseline"):
        regress(baseline, tmp_path, only=["maskrcnn"], progress=False)


def test_bad_workers_are_refused_before_earlier_runs_are_removed(tmp_path):
    baseline = write(tmp_path / "b.json", {"protocol": PROTOCOL_VERSION, "set": {
        "seed": 0, "grasps": 10, "scene": {}}, "models": {
        "oracle": {"spec": {"model": "oracle"}, **counts(0, 10, 8.0)}}})
    earlier = tmp_path / "runs" / "oracle"
    earlier.mkdir(parents=True)
    (earlier / "run.json").write_text("{}")
    with pytest.raises(UsageError, match="--workers must be at least 1"):
        regress(baseline, tmp_path / "runs", workers=0, progress=False)
    assert (earlier / "run.json").exists()


def test_update_remakes_a_baseline_of_another_protocol_on_this_protocols_set(
        tmp_path, small_config):
    baseline = write(tmp_path / "b.json", {"protocol": "1.0", "set": {
        "seed": 0, "grasps": 10, "scene": {}}, "models": {
        "oracle": {"spec": {"model": "oracle"}, **counts(9, 10, 1.0)}}})
    with pytest.raises(UsageError, match="made under protocol 1.0"):
        regress(baseline, tmp_path / "runs", progress=False)
    verdicts, _ = regress(baseline, tmp_path / "runs", update=True, progress=False,
                          new_set=FixedSet(seed=5, grasps=3, scene=small_config))
    assert verdicts == []  # nothing is judged against another protocol's counts
    doc = read_baseline(baseline)
    assert doc["protocol"] == PROTOCOL_VERSION and doc["set"]["seed"] == 5
    assert set(doc["models"]) == {"oracle"} and doc["models"]["oracle"]["attempts"] >= 3
