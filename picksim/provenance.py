"""What every result file records: the exact command, the commit, and the machine (the
experiments' results and `picksim regress`'s baseline)."""

from __future__ import annotations

import functools
import json
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"


@functools.cache
def commit() -> str:
    """The checked-out commit, with '+dirty' when tracked code differs from it (result
    files, baselines and figures written by an earlier script of the same run do not
    count). Cached: read once when a run starts (`errors.run_script`, `regress`), a long
    run records the code it started from, not what it ended on."""
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout
    sha = git("rev-parse", "HEAD").strip() or "unknown"
    changed = git("status", "--porcelain", "--untracked-files=no", "--", ".",
                  ":!experiments/results", ":!assets/baselines", ":!docs/img").strip()
    return sha + ("+dirty" if changed else "")


def repository_path(path: str | Path) -> str:
    """A path as result files write it: relative to the repository when inside it."""
    try:
        return Path(path).resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return str(path)


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown cpu"


def machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, {cpu_model()}"


def provenance() -> dict[str, Any]:
    """The command (as `python experiments/...`), commit, machine and Python of a result."""
    return {"command": " ".join(["python", *sys.argv]), "commit": commit(),
            "machine": machine(), "python": platform.python_version()}


def write_result(name: str, result: dict[str, Any], markdown: str) -> None:
    """End an experiment: experiments/results/<name>.json (the numbers, with the provenance
    the result dict carries) and <name>.md (its tables), and the tables on stdout."""
    text = markdown if markdown.endswith("\n") else markdown + "\n"
    (RESULTS / f"{name}.json").write_text(json.dumps(result, indent=2) + "\n")
    (RESULTS / f"{name}.md").write_text(text)
    print(text, end="")
