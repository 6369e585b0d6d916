"""experiments/README.md indexes the lab: it is what experiments/index.py writes, and it
names every script and every result file."""

from __future__ import annotations

import importlib.util

from picksim.provenance import RESULTS, ROOT

spec = importlib.util.spec_from_file_location("index", ROOT / "experiments" / "index.py")
index = importlib.util.module_from_spec(spec)
spec.loader.exec_module(index)

TEXT = (ROOT / "experiments" / "README.md").read_text()


def test_the_index_is_current():
    assert TEXT == index.index_text(), "run python experiments/index.py"


def test_every_result_file_and_script_is_named():
    results = {p.name for p in RESULTS.iterdir() if p.is_file() and p.name != "README.md"}
    assert {n for n in results if f"`results/{n}`" not in TEXT} == set()
    scripts = {p.name for p in (ROOT / "experiments").glob("*.py")}
    assert {s for s in scripts if f"## {s}\n" not in TEXT} == set()
