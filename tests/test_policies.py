"""The baseline policies played by the one episode loop: the random policy's records do
not depend on the worker count, the score is counted right, and the documented policy
example runs."""

import functools

import pytest

from picksim.bench.harness import play, score
from picksim.bench.policies import RandomPolicy
from picksim.bench.policy import Rules


def flat(episodes):
    """The records of played episodes, less their wall times."""
    return [{k: v for k, v in r.items() if k != "timings"} for records in episodes
            for r in records]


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
    """docs/ENV.md's "adding yours" example, as written but for its length."""
    from picksim.provenance import ROOT
    text = (ROOT / "docs" / "ENV.md").read_text()
    start = text.index("from picksim.bench.harness import play, score")
    code = text[start:text.index("```", start)]
    assert "play(CentrePolicy, 100," in code
    exec(code.replace("play(CentrePolicy, 100,", "play(CentrePolicy, 2,"), {})
    assert "'attempts'" in capsys.readouterr().out
