"""What experiment scripts do with a bad data set or cell file: a UsageError naming it,
which `run_script` ends as one line and exit 2."""

import subprocess
import sys

import pytest
from lab import inputs

from picksim.errors import UsageError
from picksim.provenance import ROOT


def test_a_missing_data_set_names_the_command_that_makes_it(tmp_path):
    with pytest.raises(UsageError) as refused:
        inputs.open_data_set(str(tmp_path / "none"), "val")
    assert inputs.GENERATE_DATA_SET in str(refused.value)


def test_a_script_ends_a_missing_data_set_with_one_line_and_exit_2(tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "experiments" / "cell_seams.py"),
                             "--data", str(tmp_path / "none")], capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cell_seams") and "none" in lines[0]


def test_the_tradeoff_ends_a_bad_cell_file_with_one_line_and_exit_2(tmp_path):
    cell = tmp_path / "cell.json"
    cell.write_text('{"leaks": {"film_crease_density": -1}}')
    result = subprocess.run([sys.executable, str(ROOT / "experiments" / "tradeoff.py"),
                             "--cell", str(cell), "--out", str(tmp_path / "runs")],
                            capture_output=True, text=True)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "film_crease_density" in lines[0], lines
    assert not (tmp_path / "runs").exists()  # refused before any folder is made
