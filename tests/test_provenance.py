"""Result files name where they came from, in paths any checkout can follow."""

import json

from picksim import provenance
from picksim.provenance import ROOT, repository_path, write_result


def test_a_result_is_written_as_json_and_markdown_and_printed(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(provenance, "RESULTS", tmp_path)
    result = {**provenance.provenance(), "rows": [1, 2]}
    write_result("probe", result, "# Probe\n\n| a |\n|---|")
    assert json.loads((tmp_path / "probe.json").read_text()) == result
    assert (tmp_path / "probe.md").read_text() == "# Probe\n\n| a |\n|---|\n"
    assert capsys.readouterr().out == "# Probe\n\n| a |\n|---|\n"
    assert result["command"].startswith("python ") and result["commit"]


def test_paths_inside_the_repository_are_written_relative_to_it(tmp_path):
    assert repository_path(ROOT / "runs" / "robot") == "runs/robot"
    assert repository_path(tmp_path) == str(tmp_path)


def test_importing_the_product_runs_no_subprocess():
    """git is asked when a run starts, never at import (a library import must not fork)."""
    import subprocess
    import sys

    code = ("import subprocess\n"
            "def refuse(*a, **k): raise SystemExit('a subprocess at import')\n"
            "subprocess.run = subprocess.Popen = subprocess.check_output = refuse\n"
            "import picksim.provenance, picksim.cli, picksim.bench.regress, picksim.errors\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
