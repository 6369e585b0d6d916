"""Fit one leak of the cell to the real cell's sealed cups: MaskRCNN on the shipped weights
at each value of the leak's one parameter, the value whose mean sealed cups per lift meet
the paper's cell (4.76), and the oracle and the oracle merging every touching pair at the
value adopted.

    python experiments/cell_fit.py --mechanism crease --values 6 8 10 12 14
    python experiments/cell_fit.py --mechanism edge --values 0.005 0.01 0.015 0.02
        [--grasps 500] [--seed 1] [--workers 2] [--out runs/cell-fit]

The leak is the only one in its cell (the rest of the cell is the protocol's): `crease` is
`Leaks.film_crease_density` (creases per metre), `edge` is `Leaks.edge_leak_length`
(metres). Mean cups are fitted by a weighted straight line over the values (weights: one
over each mean's squared standard error), solved for 4.76; the interval is the 2.5 and
97.5 percentiles of that solution over 1000 bootstrap draws of whole episodes at every
value (attempts of one tote are not independent). The fit's seed (1) is not the robot
table's (0), so the table checks the fit on totes it did not see. Every run is an ordinary
resumable run folder under --out. Writes experiments/results/cell_fit_MECHANISM.{json,md}.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from picksim.bench.harness import RunSpec, run
from picksim.bench.results import cups_text, rate_text, read_records
from picksim.errors import UsageError, run_script
from picksim.protocol import NAMED_RUNS, PROTOCOL_VERSION
from picksim.provenance import provenance, write_result
from picksim.robot.cell import CellConfig
from picksim.robot.seal import Leaks

CELL = {"mean_sealed_cups": 4.76, "dpr": 0.044}  # the paper's cell, MaskRCNN
FIELDS = {"crease": ("film_crease_density", "creases per m", 0.5),
          "edge": ("edge_leak_length", "border mean (m)", 0.0005)}  # field, unit, rounding
SUMMARY_KEYS = ("model", "attempts", "double_picks", "dpr", "dpr_ci95", "misses",
                "miss_reasons", "mean_sealed_cups", "sealed_cups_ci95")
BOOTSTRAP = 1000


def cell_with(mechanism: str, value: float) -> CellConfig:
    """The protocol's cell with this one leak and no other."""
    leaks = {"film_crease_density": 0.0, "edge_leak_length": 0.0, FIELDS[mechanism][0]: value}
    return CellConfig(leaks=Leaks(**leaks))


def episode_cups(records: list[dict[str, Any]]) -> list[np.ndarray]:
    """Each episode's sealed cups of its lifts."""
    by_episode: dict[int, list[int]] = {}
    for r in records:
        if r["lifted"]:
            by_episode.setdefault(r["episode"], []).append(r["sealed_cups"])
    return [np.array(v, float) for _, v in sorted(by_episode.items())]


def fit_line(values: np.ndarray, means: np.ndarray, sems: np.ndarray, target: float) -> float:
    """Where the weighted least-squares line of mean cups on the value meets `target`."""
    slope, intercept = np.polyfit(values, means, 1, w=1 / np.maximum(sems, 1e-9))
    if slope >= 0:
        raise UsageError("the sealed cups do not fall with the leak over these values")
    return float((target - intercept) / slope)


def mean_sem(episodes: list[np.ndarray]) -> tuple[float, float]:
    cups = np.concatenate(episodes)
    return float(cups.mean()), float(cups.std(ddof=1) / np.sqrt(len(cups)))


def fit(values: list[float], episodes: list[list[np.ndarray]], target: float,
        rng: np.random.Generator) -> dict[str, Any]:
    """The fitted value and its bootstrap interval over whole episodes."""
    x = np.array(values)
    stats = np.array([mean_sem(e) for e in episodes])
    best = fit_line(x, stats[:, 0], stats[:, 1], target)
    draws = []
    for _ in range(BOOTSTRAP):
        resampled = [[e[i] for i in rng.integers(0, len(e), len(e))] for e in episodes]
        s = np.array([mean_sem(e) for e in resampled])
        try:
            draws.append(fit_line(x, s[:, 0], s[:, 1], target))
        except UsageError:
            continue
    lo, hi = np.percentile(draws, [2.5, 97.5])
    return {"value": best, "ci95": [float(lo), float(hi)], "bootstrap_draws": len(draws)}


def run_row(name: str, mechanism: str, value: float, grasps: int, seed: int, out: Path,
            workers: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    spec = RunSpec.from_fields(grasps=grasps, seed=seed, **NAMED_RUNS[name])
    folder = out / f"{mechanism}-{value:g}" / name
    summary = run(spec, folder, workers=workers, cell_config=cell_with(mechanism, value))
    records, _ = read_records(folder / "records.jsonl")
    return {"value": value, "run": name, **{k: summary[k] for k in SUMMARY_KEYS}}, records


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mechanism", choices=sorted(FIELDS), required=True)
    parser.add_argument("--values", type=float, nargs="+", required=True)
    parser.add_argument("--grasps", type=int, default=500)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="runs/cell-fit")
    args = parser.parse_args()
    if len(args.values) < 2:
        raise UsageError("--values needs at least two values to fit a line")
    for value in args.values:
        cell_with(args.mechanism, value)  # a bad value fails before any run
    out = Path(args.out)
    rows, episodes = [], []
    for value in args.values:
        row, records = run_row("maskrcnn", args.mechanism, value, args.grasps, args.seed,
                               out, args.workers)
        rows.append(row)
        episodes.append(episode_cups(records))
    field, unit, step = FIELDS[args.mechanism]
    fitted = fit(args.values, episodes, CELL["mean_sealed_cups"], np.random.default_rng(0))
    adopted = round(round(fitted["value"] / step) * step, 6)
    checks = [run_row(name, args.mechanism, adopted, args.grasps, args.seed, out,
                      args.workers)[0] for name in ("maskrcnn", "oracle", "oracle-merge")]
    result = {**provenance(), "protocol": PROTOCOL_VERSION, "mechanism": args.mechanism,
              "field": field, "seed": args.seed, "cell": CELL, "grid": rows,
              "fit": fitted, "adopted": adopted, "at_adopted": checks}
    lo, hi = fitted["ci95"]
    md = [f"# The cell's {args.mechanism} leak fitted to the real cell's sealed cups", "",
          f"`{result['command']}` at `{result['commit']}` ({result['machine']}); the "
          f"protocol's tote, the protocol's cell but for `{field}` (no other leak), seed "
          f"{args.seed}, shipped weights. The paper's cell: MaskRCNN "
          f"{100 * CELL['dpr']:.2f} % double picks at {CELL['mean_sealed_cups']} sealed cups.",
          "", f"| {unit} | run | attempts | double picks (95 % CI) | misses "
          "| sealed cups per lift (95 % CI) |", "|---|---|---|---|---|---|"]
    for r in rows + checks:
        md.append(f"| {r['value']:g} | {r['model']} | {r['attempts']} | {r['double_picks']} = "
                  f"{rate_text(r)} | {r['misses']} | {cups_text(r)} |")
    md += ["", f"Fitted (weighted line through the MaskRCNN rows, meets "
               f"{CELL['mean_sealed_cups']} cups): **{field} = {fitted['value']:.4g} "
               f"[{lo:.4g}, {hi:.4g}]** (95 %, {fitted['bootstrap_draws']} bootstrap draws "
               f"of whole episodes); adopted {adopted:g} (rounded to {step:g}); the last "
               "three rows ran at the adopted value."]
    write_result(f"cell_fit_{args.mechanism}", result, "\n".join(md))


if __name__ == "__main__":
    run_script(main, "cell_fit.py")
