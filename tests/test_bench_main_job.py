"""experiments/bench/bench_main_job.py: the command it times is the README's main job, and
its bad input ends in one line and exit 2 before anything runs."""

import subprocess
import sys

import pytest
from experiment_script import load_script

from picksim.provenance import ROOT

bench = load_script("bench/bench_main_job")


def test_the_timed_command_is_the_readmes_main_job():
    main_job = " ".join(["picksim", *bench.command(bench.MODEL)[2:]])
    assert main_job == "picksim run --model latent --p 0.9"
    assert main_job in (ROOT / "README.md").read_text()
    assert bench.command("latent-shared")[4] == "latent-shared"


@pytest.mark.parametrize("args, says", [(["--repeats", "0"], "at least 1"),
                                        (["--beside", "latnt"], "no such model")])
def test_bad_input_is_one_line_and_exit_2(args, says):
    done = subprocess.run([sys.executable, "experiments/bench/bench_main_job.py", *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and says in done.stderr
    assert done.stderr.strip().count("\n") == 0
