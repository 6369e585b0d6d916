"""experiments/README.md indexes the lab: it is what experiments/index.py writes, and it
names every script and every result file."""

from __future__ import annotations

from experiment_script import load_script

from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import RESULTS, ROOT

index = load_script("index")

TEXT = (ROOT / "experiments" / "README.md").read_text()


def test_the_index_is_current():
    assert TEXT == index.index_text(), "run python experiments/index.py"


def test_every_result_file_and_script_is_named():
    results = {p.relative_to(RESULTS).as_posix() for p in index.result_files()}
    assert len(results) > 100 and any(n.startswith("history/") for n in results)
    assert {n for n in results if f"`results/{n}`" not in TEXT} == set()
    experiments = ROOT / "experiments"
    scripts = {p.relative_to(experiments).as_posix() for room in ("", "bench", "release")
               for p in (experiments / room).glob("*.py")}
    assert len(scripts) > 20
    assert {s for s in scripts if f"### {s}\n" not in TEXT} == set()


def test_every_script_lives_in_a_room():
    """A script outside the three rooms (a new folder under experiments/) would go
    unindexed: the lab's only other folders are its shared code and its results."""
    folders = {p.name for p in (ROOT / "experiments").iterdir() if p.is_dir()}
    assert folders - {"bench", "release", "lab", "recipes", "results", "__pycache__"} == set()


def test_current_results_are_of_this_protocol_and_history_of_older_ones():
    """A file made under an older protocol lives in results/history, a current one beside
    this README: a protocol change moves the files it outdates."""
    names = index.names_of_scripts()
    for path in index.result_files():
        _, protocol = index.result_owner(path, names)
        in_history = path.parent == index.HISTORY
        assert in_history == (protocol != PROTOCOL_VERSION), (path.name, protocol)
