"""`picksim sensitivity`: the robot's calibration sheet.

Runs the oracle and the perturbed oracles (picksim.bench.perturb) over a grid of error sizes
and puts the robot's double-pick rate beside the circle double-pick rate of the same
masks. A benchmark whose robot rate does not rise with the merge probability cannot
tell two segmentation models apart (docs/PROTOCOL.md, "Calibration: perturbed
oracles"). Each cell is an ordinary run folder, so an interrupted sheet resumes cell by
cell, episode by episode.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from picksim.bench.harness import RunSpec, run
from picksim.bench.run_options import BleedOptions, MergeOptions
from picksim.config import SceneConfig
from picksim.outdir import write_atomic
from picksim.protocol import PROTOCOL_VERSION
from picksim.robot.cell import CellConfig
from picksim.workers import LOCAL, Backend

MERGE_GRID = (0.0, 0.1, 0.25, 0.5, 1.0)
BLEED_GRID = (1, 2, 4)


@dataclass(frozen=True)
class Cell:
    """One run of the sheet: which oracle, and how large its error."""

    kind: str  # "oracle", "merge", "bleed" or "split"
    amount: float  # merge probability Q, or bleed in pixels; 0 for the oracle and split

    @property
    def folder(self) -> str:
        return self.kind if self.kind in ("oracle", "split") else f"{self.kind}-{self.amount:g}"

    def spec(self, grasps: int, seed: int) -> RunSpec:
        if self.kind == "oracle":
            return RunSpec(model="oracle", grasps=grasps, seed=seed)
        if self.kind == "merge":
            return RunSpec(model="oracle-merge", options=MergeOptions(self.amount), grasps=grasps,
                           seed=seed)
        if self.kind == "split":
            return RunSpec(model="oracle-split", grasps=grasps, seed=seed)
        return RunSpec(model="oracle-bleed", options=BleedOptions(int(self.amount)), grasps=grasps,
                       seed=seed)


def cells(merges: tuple[float, ...] = MERGE_GRID, bleeds: tuple[int, ...] = BLEED_GRID
          ) -> list[Cell]:
    """The oracle, each merge and bleed, and the split (which costs cups, not double picks:
    the sheet's check that sealed cups respond)."""
    return ([Cell("oracle", 0.0)] + [Cell("merge", q) for q in merges]
            + [Cell("bleed", float(px)) for px in bleeds] + [Cell("split", 0.0)])


def row(cell: Cell, summary: dict[str, Any]) -> dict[str, Any]:
    """The sheet's line for one cell, from its run's summary."""
    keys = ("attempts", "double_picks", "dpr", "dpr_ci95", "misses", "mean_sealed_cups",
            "circle_dpr", "planned_on_merge", "merge_cups_on_two_bags",
            "merge_cups_on_two_bags_double")
    return {"kind": cell.kind, "amount": cell.amount, "run": cell.folder,
            **{k: summary[k] for k in keys}}


def sensitivity(out: Path, grasps: int = 500, seed: int = 0, workers: int = 2,
                scene_config: SceneConfig | None = None, merges: tuple[float, ...] = MERGE_GRID,
                bleeds: tuple[int, ...] = BLEED_GRID, progress: bool = True,
                backend: Backend = LOCAL, threads: int | None = None,
                cell_config: CellConfig | None = None) -> dict[str, Any]:
    """Run (or finish) every cell of the sheet under `out` on a tote and a robot cell (the
    protocol's by default), then write the sheet's JSON, table, plot."""
    scene_config = scene_config or SceneConfig()
    cell_config = cell_config or CellConfig()
    rows = []
    for cell in cells(merges, bleeds):
        if progress:
            print(f"sensitivity: {cell.folder}", flush=True)
        summary = run(cell.spec(grasps, seed), out / cell.folder, workers, scene_config,
                      progress, backend, threads, cell_config)
        rows.append(row(cell, summary))
    doc = {"protocol": PROTOCOL_VERSION, "grasps": grasps, "seed": seed,
           "scene": scene_config.to_dict(), "cell": cell_config.to_dict(), "rows": rows}
    write_atomic(out / "sensitivity.json", (json.dumps(doc, indent=2) + "\n").encode())
    write_atomic(out / "sensitivity.md", (format_sheet(rows) + "\n").encode())
    plot_sheet(rows, out / "sensitivity.png")
    return doc


def _pct(x: float) -> str:
    return "-" if math.isnan(x) else f"{100 * x:.2f} %"  # nan: no circle fit any mask


def format_sheet(rows: list[dict[str, Any]]) -> str:
    """Markdown: robot double-pick rate with its Wilson interval beside the circle rate."""
    lines = ["| perturbation | attempts | robot double picks (95 % CI) | circle DPR | "
             "misses | sealed cups | grasps on a merge | of those, cups on two bags | "
             "of those, double |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        name = {"oracle": "oracle", "merge": f"merge Q = {r['amount']:g}",
                "bleed": f"bleed {r['amount']:g} px", "split": "split at the middle"}[r["kind"]]
        lo, hi = r["dpr_ci95"]
        lines.append(f"| {name} | {r['attempts']} | {r['double_picks']} ({_pct(r['dpr'])}, "
                     f"{_pct(lo)}-{_pct(hi)}) | {_pct(r['circle_dpr'])} | {r['misses']} | "
                     f"{r['mean_sealed_cups']:.2f} | {r['planned_on_merge']} | "
                     f"{r['merge_cups_on_two_bags']} | {r['merge_cups_on_two_bags_double']} |")
    return "\n".join(lines)


def plot_sheet(rows: list[dict[str, Any]], path: Path) -> None:
    """Robot double-pick rate (Wilson 95 %) and circle rate against Q and against px."""
    figure = Figure(figsize=(10, 4), layout="constrained")
    oracle = [r for r in rows if r["kind"] == "oracle"]
    for axis, kind, label in zip(figure.subplots(1, 2), ("merge", "bleed"),
                                 ("merge probability Q of touching pairs",
                                  "bleed of every mask (px)"), strict=True):
        points = oracle + [r for r in rows if r["kind"] == kind]
        x = [r["amount"] for r in points]
        y = [100 * r["dpr"] for r in points]
        err = [[100 * (r["dpr"] - r["dpr_ci95"][0]) for r in points],
               [100 * (r["dpr_ci95"][1] - r["dpr"]) for r in points]]
        axis.errorbar(x, y, yerr=err, marker="o", capsize=3, label="robot (Wilson 95 %)")
        axis.plot(x, [100 * r["circle_dpr"] for r in points], "s--",
                  label="circle DPR of the same masks")
        axis.set_xlabel(label)
        axis.set_ylabel("double-pick rate (%)")
        axis.grid(alpha=0.3)
        axis.legend()
    figure.suptitle(f"picksim {PROTOCOL_VERSION}: robot response to mask errors "
                    f"(oracle at 0)")
    write_atomic(path, lambda tmp: figure.savefig(tmp, dpi=110))
