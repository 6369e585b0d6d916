"""A run's results, read without the run machinery: its records, its summary (the robot
table's row), and tables comparing runs with their significance tests."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

from picksim.bench.diagnosis import conversion
from picksim.bench.stats import fisher_exact, mann_whitney, mean_interval, wilson_interval
from picksim.errors import UsageError
from picksim.protocol import PROTOCOL_VERSION
from segmentation.jsonl import read_jsonl


def read_records(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """Records of finished episodes, and whether anything else (torn, unfinished) was there."""
    records, dirty = read_jsonl(path)
    finished = {r["episode"] for r in records if r.get("final")}
    kept = [r for r in records if r["episode"] in finished]
    return kept, dirty or len(kept) != len(records)


def summarize(records: list[dict[str, Any]], label: str, seed: int, config: dict[str, Any]
              ) -> dict[str, Any]:
    """The robot table's row for a run, with its intervals and where the time went."""
    attempts = len(records)
    counts = Counter(r["outcome"] for r in records)
    sealed = [r["sealed_cups"] for r in records if r["lifted"]]
    refusals = sum(r["failure"] == "no_open_cup" for r in records)
    mean, lo, hi = mean_interval(sealed)
    phases: Counter = Counter()
    for r in records:
        phases.update(r["timings"])
    return {"model": label, "protocol": PROTOCOL_VERSION, "attempts": attempts,
            "episodes": len({r["episode"] for r in records}),
            "singles": counts["single"], "double_picks": counts["double"],
            "misses": counts["miss"], "dpr": counts["double"] / attempts if attempts else 0.0,
            "dpr_ci95": list(wilson_interval(counts["double"], attempts)),
            # A model that finds no cup it trusts "attempts" without moving; per grasp that
            # opened a cup its double-pick rate does not gain from those refusals.
            "grasps_with_open_cups": attempts - refusals,
            "dpr_per_open_grasp": counts["double"] / (attempts - refusals)
            if attempts > refusals else 0.0,
            "mean_sealed_cups": mean, "sealed_cups_ci95": [lo, hi],
            "miss_reasons": dict(Counter(r["failure"] for r in records
                                         if r["outcome"] == "miss")),
            **conversion(records),
            "mean_phase_s": {k: v / max(attempts, 1) for k, v in sorted(phases.items())},
            "seed": seed, "config": config}


def load_run(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A finished run's summary and records, or a usage error naming what is missing."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        raise UsageError(f"{folder} has no readable summary.json; is it a picksim run?") from None
    if not isinstance(summary, dict) or not {"model", "attempts", "double_picks"} <= set(summary):
        raise UsageError(f"{folder}/summary.json is not a picksim run's summary")
    records, _ = read_records(folder / "records.jsonl")
    return summary, records


def compare(folders: list[Path], alpha: float = 0.05, allow_protocol_mismatch: bool = False
            ) -> str:
    """The table of several runs, each tested against the first: Fisher's exact test on
    double picks, Mann-Whitney U on sealed cups per lifted grasp; * marks p < alpha."""
    runs = [load_run(Path(f)) for f in folders]
    versions = {s.get("protocol", "unknown") for s, _ in runs}
    if len(versions) > 1 and not allow_protocol_mismatch:
        raise UsageError(f"runs of different protocol versions ({', '.join(sorted(versions))}) "
                         "are not comparable; pass --allow-protocol-mismatch to compare anyway")
    base_summary, base_records = runs[0]
    base_cups = [r["sealed_cups"] for r in base_records if r["lifted"]]
    marks, notes = [""], []
    for summary, records in runs[1:]:
        p_dpr = fisher_exact(summary["double_picks"], summary["attempts"],
                             base_summary["double_picks"], base_summary["attempts"])
        p_cups = mann_whitney([r["sealed_cups"] for r in records if r["lifted"]], base_cups)
        marks.append("*" if p_dpr < alpha else "")
        notes.append(f"{summary['model']} vs {base_summary['model']}: Fisher p = {p_dpr:.4f} "
                     f"(double picks), Mann-Whitney p = {p_cups:.4f} (sealed cups)")
    table = format_table([s for s, _ in runs], marks)
    if len(versions) > 1:
        notes.append(f"WARNING: protocol versions differ: {', '.join(sorted(versions))}")
    if len(runs) < 2:  # nothing was compared: no tests, no legend for their marks
        return "\n".join([table, *(["", *notes] if notes else [])])
    return "\n".join([table, "", *notes, f"* double-pick rate differs from the first run "
                       f"at p < {alpha} (Fisher's exact test)."])


def rate_text(summary: dict[str, Any]) -> str:
    """A run's double-pick rate with its Wilson interval: '4.09 % [3.03, 5.50]'."""
    lo, hi = summary["dpr_ci95"]
    return f"{100 * summary['dpr']:.2f} % [{100 * lo:.2f}, {100 * hi:.2f}]"


def cups_text(summary: dict[str, Any]) -> str:
    """A run's mean sealed cups with its interval: '7.67 [7.56, 7.77]'."""
    lo, hi = summary["sealed_cups_ci95"]
    return f"{summary['mean_sealed_cups']:.2f} [{lo:.2f}, {hi:.2f}]"


def format_table(rows: list[dict[str, Any]], marks: list[str] | None = None) -> str:
    """The paper's robot table: model, double-pick rate with CI, sealed cups with CI, misses."""
    lines = ["| model | attempts | double pick rate (95 % CI) | avg sealed cups (95 % CI) | "
             "misses |", "|---|---|---|---|---|"]
    for k, s in enumerate(rows):
        mark = marks[k] if marks else ""
        lines.append(f"| {s['model']} | {s['attempts']} | {rate_text(s)}{mark} | "
                     f"{cups_text(s)} | {s['misses']} |")
    return "\n".join(lines)
