"""Append-only JSONL logs (a run's records, a data set's progress, an evaluation's cache),
read back whole records only: a run killed mid-write leaves a torn last line, whose work
a resumed run does again rather than trusting it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def read_jsonl(path: Path) -> tuple[list[Any], bool]:
    """The parsed lines of `path` ([] when it does not exist), and whether a line was torn."""
    if not path.exists():
        return [], False
    records, torn = [], False
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            torn = True
    return records, torn
