"""Which of the benchmark's conclusions hold whatever makes the film leak? The headline runs
(MaskRCNN, MaskRCNN eroded 2 and 3 px, every shipped latent at p = 0.9) under each named
cell, and every claim judged in each.

    python experiments/claims.py [--cells assets/cells/no_leak.json
        assets/cells/creases.json assets/cells/edge_leak.json] [--grasps 500] [--seed 0]
        [--workers 2] [--out runs/claims]

A leak that ignores the masks (creases) and one that follows the outlines masks are meant
to find (the loose border at the edge) take cups in different places: the first from
every grasp alike, the second most from grasps planned on masks that end short of a bag's
edge or merge two bags. A conclusion README states must hold in every cell; one that
holds in some only depends on the mechanism, and says so. Tests: Fisher's exact test,
one-sided, on double picks; Welch's t test, one-sided, on sealed cups per lift; both at
0.05. The same seed and starting totes in every cell. Every run is a resumable run folder
under --out. Writes experiments/results/claims.{json,md}.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from scipy import stats

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import cups_text, rate_text, read_records
from picksim.errors import run_script
from picksim.protocol import NAMED_RUNS, PROTOCOL_VERSION
from picksim.provenance import provenance, repository_path, write_result
from picksim.robot.cell import CellConfig

CELLS = ("assets/cells/no_leak.json", "assets/cells/creases.json",
         "assets/cells/edge_leak.json")
MASKRCNN = ("maskrcnn", "maskrcnn-erode2", "maskrcnn-erode3")
LATENTS = ("latent-p0.9", "latent-conv-p0.9", "latent-placed-p0.9", "latent-spatial-p0.9")
ALPHA = 0.05
CUPS_MARGIN = 0.1  # the reproduction target: the latent's cups at least MaskRCNN's - 0.1
REAL_DPR = (0.02, 0.08)  # the cell's MaskRCNN band (issue targets; the paper: 4.40 %)


@dataclass(frozen=True)
class Run:
    """A run's summary and the sealed cups of its lifts."""

    summary: dict[str, Any]
    cups: list[int]

    @property
    def doubles(self) -> tuple[int, int]:
        return self.summary["double_picks"], self.summary["attempts"]


def fewer_doubles(a: Run, b: Run) -> float:
    """One-sided Fisher p that a double-picks less often than b."""
    (da, na), (db, nb) = a.doubles, b.doubles
    return float(stats.fisher_exact([[da, na - da], [db, nb - db]], alternative="less").pvalue)


def fewer_cups(a: Run, b: Run) -> float:
    """One-sided Welch p that a seals fewer cups per lift than b."""
    return float(stats.ttest_ind(a.cups, b.cups, equal_var=False, alternative="less").pvalue)


@dataclass(frozen=True)
class Claim:
    text: str
    judge: Callable[[dict[str, Run]], tuple[bool, str]]


def _mean(run_: Run) -> float:
    return run_.summary["mean_sealed_cups"]


def claims() -> list[Claim]:
    """Every conclusion the robot tables are read for, as a judgement on one cell's runs."""
    out = [
        Claim("MaskRCNN double-picks within the real cell's band (2-8 %)",
              lambda r: (REAL_DPR[0] <= r["maskrcnn"].summary["dpr"] <= REAL_DPR[1],
                         rate_text(r["maskrcnn"].summary))),
        Claim("MaskRCNN seals 4-6 cups per lift (the real cell: 4.76)",
              lambda r: (4.0 <= _mean(r["maskrcnn"]) <= 6.0, cups_text(r["maskrcnn"].summary))),
    ]
    for px in (2, 3):
        name = f"maskrcnn-erode{px}"
        out += [
            Claim(f"eroding MaskRCNN's masks {px} px lowers its double picks",
                  lambda r, n=name: _p(fewer_doubles(r[n], r["maskrcnn"]))),
            Claim(f"eroding MaskRCNN's masks {px} px costs sealed cups",
                  lambda r, n=name: _p(fewer_cups(r[n], r["maskrcnn"]))),
        ]
    for latent in LATENTS:
        label = latent.removesuffix("-p0.9")
        out += [
            Claim(f"{label} (p = 0.9) double-picks less than MaskRCNN",
                  lambda r, n=latent: _p(fewer_doubles(r[n], r["maskrcnn"]))),
            Claim(f"{label} seals at least MaskRCNN's cups less {CUPS_MARGIN}",
                  lambda r, n=latent: (_mean(r[n]) >= _mean(r["maskrcnn"]) - CUPS_MARGIN,
                                       f"{_mean(r[n]) - _mean(r['maskrcnn']):+.2f}")),
            Claim(f"{label} double-picks less than MaskRCNN eroded 2 px, at no fewer cups",
                  lambda r, n=latent: _beats_erosion(r[n], r["maskrcnn-erode2"])),
        ]
    return out


def _p(p: float) -> tuple[bool, str]:
    return p < ALPHA, f"p = {p:.3g}"


def _beats_erosion(latent: Run, eroded: Run) -> tuple[bool, str]:
    p = fewer_doubles(latent, eroded)
    more_cups = _mean(latent) >= _mean(eroded) - CUPS_MARGIN
    return p < ALPHA and more_cups, f"p = {p:.3g}, cups {_mean(latent) - _mean(eroded):+.2f}"


def verdict_table(judged: list[dict[str, Any]], names: list[str]) -> str:
    """Each claim's verdict and evidence per cell, as Markdown (README quotes it)."""
    lines = ["| claim | " + " | ".join(f"`{n}`" for n in names) + " | in every cell |",
             "|---|" + "---|" * len(names) + "---|"]
    for j in judged:
        marks = " | ".join(("yes" if j["cells"][n]["holds"] else "**no**")
                           + f" ({j['cells'][n]['evidence']})" for n in names)
        lines.append(f"| {j['claim']} | {marks} | {'yes' if j['holds_in_all'] else '**no**'} |")
    return "\n".join(lines)


def run_cell(cell_path: str, grasps: int, seed: int, workers: int, out: Path
             ) -> dict[str, Run]:
    cell = CellConfig.load(cell_path)
    runs = {}
    for name in MASKRCNN + LATENTS:
        folder = out / Path(cell_path).stem / name
        summary = run(RunSpec.from_fields(grasps=grasps, seed=seed, **NAMED_RUNS[name]), folder,
                      workers=workers, cell_config=cell)
        records, _ = read_records(folder / "records.jsonl")
        runs[name] = Run(summary, [r["sealed_cups"] for r in records if r["lifted"]])
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cells", nargs="+", default=list(CELLS))
    parser.add_argument("--grasps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/claims")
    args = parser.parse_args()
    for path in args.cells:
        CellConfig.load(path)  # a bad cell fails before any run
    names = [Path(p).stem for p in args.cells]
    cells = {name: run_cell(path, args.grasps, args.seed, args.workers, Path(args.out))
             for name, path in zip(names, args.cells, strict=True)}
    judged = []
    for claim in claims():
        verdicts = {name: claim.judge(runs) for name, runs in cells.items()}
        judged.append({"claim": claim.text, "cells": {n: {"holds": ok, "evidence": why}
                                                       for n, (ok, why) in verdicts.items()},
                       "holds_in_all": all(ok for ok, _ in verdicts.values())})
    result = {**provenance(), "protocol": PROTOCOL_VERSION, "seed": args.seed,
              "cells": {n: {"file": repository_path(p), "config": CellConfig.load(p).to_dict()}
                        for n, p in zip(names, args.cells, strict=True)},
              "runs": {n: {r: runs[r].summary for r in runs} for n, runs in cells.items()},
              "claims": judged}
    md = ["# Which conclusions hold in every cell", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the "
          f"protocol's tote, seed {args.seed}, shipped weights; cells: "
          + ", ".join(f"`{repository_path(p)}`" for p in args.cells) + ".", "",
          "| run | " + " | ".join(f"{n}: double picks (95 % CI) | {n}: sealed cups"
                                   for n in names) + " |",
          "|---|" + "---|---|" * len(names)]
    for name in MASKRCNN + LATENTS:
        cells_text = " | ".join(f"{cells[n][name].summary['double_picks']}/"
                                f"{cells[n][name].summary['attempts']} = "
                                f"{rate_text(cells[n][name].summary)} | "
                                f"{cups_text(cells[n][name].summary)}" for n in names)
        md.append(f"| {cells[names[0]][name].summary['model']} | {cells_text} |")
    md += ["", verdict_table(judged, names)]
    md += ["", f"Tests one-sided at {ALPHA}: Fisher's exact test on double picks, Welch's t "
               "test on sealed cups per lift."]
    write_result("claims", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "claims.py")
