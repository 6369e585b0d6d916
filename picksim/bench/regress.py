"""`picksim regress`: the double-pick regression a project puts in its CI.

A baseline file fixes a set of starting totes (run seed, attempts, scene config, protocol
version) and holds, per model, the counts it made on that set. A regression run picks the
same set with each model as it is now and fails a model whose double-pick rate is higher
than its baseline's by a one-sided Fisher exact test at alpha 0.05, or whose mean sealed
cups fell by more than 0.3.

Why Fisher on the two counts, not an exact binomial test against the baseline rate: the
baseline rate is itself an estimate from as many attempts as the new run, not a known
truth. Testing against it as if it were exact ignores its noise: against a baseline
that drew 1 double pick in 400, a binomial test rejects an unchanged 0.7 % model in 31 %
of runs, and over the baselines such a model draws, in 11 % (twice alpha). Fisher
conditions on the total of both counts and holds alpha for two samples of equal
standing; at rates this low it is conservative (size 0.014 at 400 attempts and 0.7 %).

Records of a fixed seed are the same on one machine, so an unchanged model reproduces its
baseline exactly there; on other CPUs floating point may move a mask edge and a grasp,
which is why the verdict is a test and not an equality.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from picksim.bench.harness import RunSpec, run
from picksim.bench.stats import detectable_rate, fisher_greater
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.outdir import write_atomic
from picksim.protocol import NAMED_RUNS, PROTOCOL_VERSION
from picksim.provenance import commit, machine
from picksim.robot.cell import CellConfig, split_stored_scene
from picksim.workers import LOCAL, Backend

SET_VERSION = 1  # bump when the fixed set (seed, attempts) is chosen anew
ALPHA = 0.05
MAX_CUPS_DROP = 0.3  # mean sealed cups per lifted grasp may fall by at most this much
POWER = 0.8

# The fixed set, 400 attempts per model: oracle, MaskRCNN and latent p = 0.9 take about 8
# minutes together on a 2-core AMD EPYC (0.45, 0.57 and 1.30 s per attempt on one worker,
# 2 workers), 15 on a 2-core Xeon at 2.0 GHz. With 400 each, a one-sided Fisher test at
# alpha 0.05 detects with 80 % power a rise from 0.2 % to 2.2 % (oracle), 0.7 % to 3.3 % (MaskRCNN),
# 0.1 % to 2.0 % (latent): a model that merges every touching pair (6.5 %) is caught, a
# latent model falling back to MaskRCNN's 0.7 % is not. The baseline records the exact
# detectable rate of each of its models (`detectable_dpr`).
@dataclass(frozen=True)
class FixedSet:
    """The starting totes every model of a baseline picks: episodes of this run seed."""

    seed: int = 2026  # apart from the seed of the robot table and the sensitivity sheet (0)
    grasps: int = 400
    scene: SceneConfig = SceneConfig()
    cell: CellConfig = CellConfig()


# The runs a baseline holds unless --models names others (names of protocol.NAMED_RUNS).
STANDARD_RUNS = ("oracle", "maskrcnn", "latent-p0.9")


@dataclass(frozen=True)
class Verdict:
    """One model's regression check: baseline against now."""

    name: str
    base_attempts: int
    base_double: int
    base_cups: float
    attempts: int
    double: int
    cups: float
    p_value: float
    verdict: str  # "pass", "more double picks", "fewer sealed cups", or both

    @property
    def failed(self) -> bool:
        return self.verdict != "pass"


def judge(name: str, base: dict[str, Any], now: dict[str, Any]) -> Verdict:
    """The verdict on one model from its baseline counts and its counts now."""
    p_value = fisher_greater(now["double_picks"], now["attempts"], base["double_picks"],
                             base["attempts"])
    faults = []
    if p_value < ALPHA:
        faults.append("more double picks")
    if now["mean_sealed_cups"] < base["mean_sealed_cups"] - MAX_CUPS_DROP:
        faults.append("fewer sealed cups")
    return Verdict(name, base["attempts"], base["double_picks"], base["mean_sealed_cups"],
                   now["attempts"], now["double_picks"], now["mean_sealed_cups"], p_value,
                   ", ".join(faults) or "pass")


def format_verdicts(verdicts: list[Verdict]) -> str:
    lines = ["| model | baseline DPR | now DPR | Fisher p (now > baseline) | baseline cups | "
             "now cups | verdict |", "|---|---|---|---|---|---|---|"]
    for v in verdicts:
        lines.append(f"| {v.name} | {v.base_double}/{v.base_attempts} "
                     f"({100 * v.base_double / v.base_attempts:.2f} %) | {v.double}/{v.attempts}"
                     f" ({100 * v.double / v.attempts:.2f} %) | {v.p_value:.4f} | "
                     f"{v.base_cups:.2f} | {v.cups:.2f} | {v.verdict.upper()} |")
    return "\n".join(lines)


def read_baseline(path: Path, any_protocol: bool = False) -> dict[str, Any]:
    """A baseline file, checked to be one and (unless `any_protocol`: --update remakes it)
    to belong to this protocol."""
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"no baseline at {path}; make one with picksim regress --baseline "
                         f"{path} --update") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        raise UsageError(f"baseline {path} is not a readable JSON file") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("models"), dict) \
            or not isinstance(doc.get("set"), dict):
        raise UsageError(f"baseline {path} is malformed: it needs 'set' and 'models'")
    if doc.get("protocol") != PROTOCOL_VERSION and not any_protocol:
        raise UsageError(f"baseline {path} was made under protocol {doc.get('protocol')}, this "
                         f"is {PROTOCOL_VERSION}; remake it with --update")
    if not {"seed", "grasps", "scene"} <= set(doc["set"]):
        raise UsageError(f"baseline {path} is malformed: its set needs seed, grasps, scene")
    for name, entry in doc["models"].items():
        if not {"spec", "attempts", "double_picks", "mean_sealed_cups"} <= set(entry):
            raise UsageError(f"baseline {path}: model {name!r} lacks its spec or counts")
    return doc


def run_spec(name: str, fields: dict[str, Any], seed: int, grasps: int) -> RunSpec:
    """The RunSpec of one baseline entry on the fixed set."""
    if not isinstance(fields, dict) or "model" not in fields or {"seed", "grasps"} & set(fields):
        raise UsageError(f"baseline model {name!r}: its spec must name a model, and not the "
                         "set's seed or grasps")
    try:
        spec = RunSpec.from_fields(**fields, seed=seed, grasps=grasps)
    except UsageError as exc:
        raise UsageError(f"baseline model {name!r}: {exc}") from None
    spec.validate()
    return spec


def baseline_fields(spec: RunSpec) -> dict[str, Any]:
    """A spec as a baseline entry writes it: the model and, by flat name, what differs from
    the defaults (its options' and the run's), less the set's seed and length."""
    spec, default = spec.resolved(), RunSpec(model=spec.model).resolved()
    changed = {f.name: getattr(spec.options, f.name) for f in dataclasses.fields(spec.options)
               if getattr(spec.options, f.name) != getattr(default.options, f.name)}
    changed.update({k: v for k, v in spec.to_dict().items()
                    if k not in ("model", "options", "seed", "grasps")
                    and v != getattr(default, k)})
    return {"model": spec.model, **changed}


def run_folder(out: Path, name: str) -> Path:
    """Where a model's run lies: its name, with an import path's ':' made file-safe."""
    return out / name.replace(":", "-").replace("/", "-")


def _start_over(out: Path, names: list[str]) -> None:
    """Remove this regression's earlier run folders in `out` (only picksim runs of these
    names), so that a changed model is never judged on records of the old one."""
    for name in names:
        folder = run_folder(out, name)
        if (folder / "run.json").is_file():
            shutil.rmtree(folder)


def regress(baseline_path: Path, out: Path, only: list[str] | None = None,
            update: bool = False, models: list[str] | None = None, workers: int = 2,
            resume: bool = False, progress: bool = True, new_set: FixedSet = FixedSet(),
            backend: Backend = LOCAL, threads: int | None = None,
            cell: CellConfig | None = None) -> tuple[list[Verdict], dict[str, Any]]:
    """Run the fixed set for the baseline's models (or `only` those) and judge each;
    with `update`, write the baseline anew from these runs (a new baseline file uses
    `new_set`; `cell`, a cell other than the baseline's). Returns the verdicts (none for
    models new to the baseline) and the regression document written to out."""
    commit()  # the code the regression starts from (cached for its document)
    if models and not update:
        raise UsageError("--models chooses what a new baseline holds; it needs --update")
    if cell is not None and not update:
        raise UsageError("--cell chooses the cell a new baseline is made on; it needs "
                         "--update (a regression runs on its baseline's cell)")
    if workers < 1:  # before _start_over removes anything
        raise UsageError(f"--workers must be at least 1, got {workers}")
    backend.validate()
    old = (read_baseline(baseline_path, any_protocol=update)
           if (baseline_path.exists() or not update) else None)
    entries = {name: e["spec"] for name, e in old["models"].items()} if old else {}
    if old is not None and old["protocol"] != PROTOCOL_VERSION:
        old = None  # --update under a new protocol: its models, on this protocol's set
    if old is not None:
        seed, grasps = old["set"]["seed"], old["set"]["grasps"]
        scene = SceneConfig.from_dict(split_stored_scene(old["set"]["scene"])[0])
        stored_cell = CellConfig.from_dict(old["set"].get("cell", {}))
    else:
        seed, grasps, scene = new_set.seed, new_set.grasps, new_set.scene
        stored_cell = new_set.cell
    cell = cell or stored_cell
    if models or not entries:
        entries = {name: NAMED_RUNS.get(name, {"model": name})
                   for name in (models or STANDARD_RUNS)}
    names = list(entries)
    if only:
        unknown = sorted(set(only) - set(names))
        if unknown:
            raise UsageError(f"--only {', '.join(unknown)}: not in the baseline "
                             f"(it holds {', '.join(names)})")
        names = [n for n in names if n in only]
    if cell != stored_cell and only:
        raise UsageError("a baseline on another cell reruns every model: drop --only")
    specs = {name: run_spec(name, entries[name], seed, grasps) for name in names}
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create output folder {out}: {exc.strerror}") from None
    if not resume:
        _start_over(out, names)
    summaries = {}
    for name, spec in specs.items():
        if progress:
            print(f"regress: {name} ({spec.label}), {grasps} attempts, seed {seed}")
        summaries[name] = run(spec, run_folder(out, name), workers=workers, scene_config=scene,
                              progress=progress, backend=backend, threads=threads,
                              cell_config=cell)
    verdicts = [judge(name, old["models"][name], summaries[name]) for name in names
                if old is not None and name in old["models"]]
    doc = {"baseline": str(baseline_path), "protocol": PROTOCOL_VERSION, "commit": commit(),
           "machine": machine(), "alpha": ALPHA, "max_cups_drop": MAX_CUPS_DROP,
           "passed": not any(v.failed for v in verdicts),
           "models": [dataclasses.asdict(v) for v in verdicts]}
    write_atomic(out / "regress.json", (json.dumps(doc, indent=2) + "\n").encode())
    if update:
        _write_baseline(baseline_path, old, seed, grasps, scene, cell, specs, summaries)
    return verdicts, doc


def _write_baseline(path: Path, old: dict[str, Any] | None, seed: int, grasps: int,
                    scene: SceneConfig, cell: CellConfig, specs: dict[str, RunSpec],
                    summaries: dict[str, dict[str, Any]]) -> None:
    """The baseline file, rewritten whole and atomically; models not rerun are kept."""
    models = dict(old["models"]) if old is not None else {}
    for name, spec in specs.items():
        s = summaries[name]
        models[name] = {"spec": baseline_fields(spec), "label": s["model"],
                        "attempts": s["attempts"], "double_picks": s["double_picks"],
                        "dpr": s["dpr"], "mean_sealed_cups": s["mean_sealed_cups"],
                        "misses": s["misses"],
                        "detectable_dpr": detectable_rate(s["dpr"], s["attempts"], ALPHA, POWER),
                        "commit": commit()}
    doc = {"protocol": PROTOCOL_VERSION, "set_version": SET_VERSION,
           "set": {"seed": seed, "grasps": grasps, "scene": scene.to_dict(),
                   "cell": cell.to_dict()},
           "test": f"one-sided Fisher exact test at alpha {ALPHA} on double picks; mean "
                   f"sealed cups may fall by at most {MAX_CUPS_DROP}",
           "power": f"detectable_dpr: the rate each model may rise to that the test catches "
                    f"with {POWER:.0%} power on {grasps} attempts",
           "commit": commit(), "machine": machine(), "models": models}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, (json.dumps(doc, indent=2) + "\n").encode())
    except OSError as exc:
        raise UsageError(f"cannot write baseline {path}: {exc.strerror}") from None
