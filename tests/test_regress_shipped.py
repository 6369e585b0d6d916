"""The project's own double-pick regression, as a user's CI would run `picksim regress`:
the shipped baseline (assets/baselines/dpr.json) for the oracle, whose counts rest on
the simulator, the cell and the planner that every model's counts rest on.

The learned models' rows (12 of the 15 minutes of all three on a 2-core Xeon at
2.0 GHz) are left to `picksim regress` itself, run and recorded whenever the baseline is
remade: with them the test command would take over the 25 minutes CI may."""

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_the_shipped_oracle_has_not_regressed(tmp_path):
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "regress", "--only", "oracle",
                             "--out", str(tmp_path), "--workers", "2"],
                            capture_output=True, text=True)
    print(result.stdout)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / "regress.json").read_text())
    assert report["passed"]
    assert [m["name"] for m in report["models"]] == ["oracle"]
    assert report["models"][0]["attempts"] >= 400
