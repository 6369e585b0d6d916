"""The project's own double-pick regression: the shipped models against the shipped
baseline (experiments/baselines/dpr.json), as a user's CI would run `picksim regress`."""

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_the_shipped_models_have_not_regressed(tmp_path):
    result = subprocess.run([sys.executable, "-m", "picksim.cli", "regress", "--out",
                             str(tmp_path), "--workers", "2"], capture_output=True, text=True)
    print(result.stdout)
    assert result.returncode == 0, result.stdout + result.stderr
    report = json.loads((tmp_path / "regress.json").read_text())
    assert report["passed"]
    assert {m["name"] for m in report["models"]} == {"oracle", "maskrcnn", "latent-p0.9"}
