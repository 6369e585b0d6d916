"""The env's baseline policies: the planner as a policy plays the records `picksim run`
makes, the random policy's records do not depend on the worker count, and the score is
counted right."""

import functools
import json

import pytest

from picksim.bench.harness import run
from picksim.bench.policies import PlannerPolicy, RandomPolicy, Rules, play, score
from picksim.bench.runspec import RunSpec


def flat(episodes):
    return [r for records in episodes for r in records]


def test_the_planner_as_a_policy_plays_what_picksim_run_records(tmp_path, small_config):
    spec = RunSpec(model="oracle", grasps=8, seed=3)
    run(spec, tmp_path, workers=1, scene_config=small_config, progress=False)
    expected = [json.loads(line) for line in (tmp_path / "records.jsonl").read_text().splitlines()]
    played = flat(play(functools.partial(PlannerPolicy, spec), 8, Rules(seed=3),
                       scene=small_config))
    keys = ("episode", "step", "outcome", "sealed_cups", "lifted", "failure", "reward")
    assert [{k: r[k] for k in keys} for r in played] == [
        {k: (list(r[k]) if k == "lifted" else r[k]) for k in keys} for r in expected]


@pytest.mark.slow
def test_random_records_do_not_depend_on_the_worker_count(small_config):
    policy = functools.partial(RandomPolicy, 5)
    one = flat(play(policy, 12, Rules(seed=1), scene=small_config))
    two = flat(play(policy, 12, Rules(seed=1), scene=small_config, workers=2))
    assert one == two and len(one) >= 12
    other = flat(play(functools.partial(RandomPolicy, 6), 12, Rules(seed=1), scene=small_config))
    assert [r["outcome"] for r in other] != [r["outcome"] for r in one] or other != one


def test_the_score_counts_outcomes_and_rewards():
    records = [{"episode": 0, "outcome": o, "reward": w, "sealed_cups": c, "lifted": up}
               for o, w, c, up in [("single", 1.0, 6, [1]), ("double", -5.0, 8, [1, 2]),
                                  ("miss", 0.0, 0, []), ("single", 1.0, 4, [3])]]
    row = score(records)
    assert row["attempts"] == 4 and row["single_rate"] == 0.5 and row["dpr"] == 0.25
    assert row["miss_rate"] == 0.25 and row["mean_reward"] == pytest.approx(-0.75)
    assert row["mean_sealed_cups"] == pytest.approx(6.0)
    assert row["dpr_ci95"][0] < 0.25 < row["dpr_ci95"][1]


def test_readmes_policy_example_runs(capsys):
    """README's "adding yours" example, as written but for its length."""
    from picksim.provenance import ROOT
    text = (ROOT / "README.md").read_text()
    start = text.index("from picksim.bench.policies import Rules, play, score")
    code = text[start:text.index("```", start)]
    assert "play(CentrePolicy, 100," in code
    exec(code.replace("play(CentrePolicy, 100,", "play(CentrePolicy, 2,"), {})
    assert "'attempts'" in capsys.readouterr().out
