"""The `picksim` command line. Bad input ends in one line on stderr and exit code 2."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from picksim.bench.registry import BUILTINS, builtin_help, eval_target
from picksim.bench.run_options import BleedOptions, MergeOptions, SampleOptions
from picksim.bench.runspec import RunSpec
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim_assets import (
    BASELINE,
    CELLS_DIR,
    TOTES_DIR,
    shipped_names,
    shipped_or_path,
)
from segmentation.modes import LATENT_MODES
from segmentation.recipes import recipe_names

if TYPE_CHECKING:
    from picksim.robot.cell import CellConfig
    from picksim.workers import Backend


class _Help(argparse.HelpFormatter):
    """Every option's default in its help line; options whose default is None say theirs
    in words."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("%(default)" in text or not action.option_strings
                or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """argparse, but its errors are one line (no usage dump), exit code 2, and --help shows
    the defaults."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"picksim: error: {message}\n")


def _load_config(text: str | None) -> SceneConfig:
    return SceneConfig() if text is None else SceneConfig.load(shipped_or_path(text, TOTES_DIR))


def _load_cell(text: str | None) -> CellConfig | None:
    from picksim.robot.cell import CellConfig

    return None if text is None else CellConfig.load(shipped_or_path(text, CELLS_DIR))


def _backend(args: argparse.Namespace) -> Backend:
    from picksim.workers import Backend

    return Backend(args.backend, args.ray_address)


def _add_backend(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--backend", choices=["local", "ray"], default="local",
                        help="worker processes here, or on Ray (picksim[ray])")
    parser.add_argument("--ray-address", help="with --backend ray: a running cluster "
                        "(default: start Ray on this machine)")


CONFIG_HELP = (f"a shipped tote ({', '.join(shipped_names(TOTES_DIR))}) or a JSON file of "
               "SceneConfig overrides (default: the protocol's tote)")
CELL_HELP = (f"a shipped cell ({', '.join(shipped_names(CELLS_DIR))}) or a JSON file of "
             "CellConfig overrides (default: the protocol's cell)")
SEED_HELP = "the one seed every random choice follows"
WORKERS_HELP = "worker processes (the records do not depend on it)"


def _add_threads(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--threads", type=int, help="torch threads per worker (default: "
                        "OMP_NUM_THREADS if set, else 1)")


def _output_file(text: str, suffix: str) -> Path:
    """A command's one output file: a `suffix` file in a folder that exists; a folder, a
    name without the suffix or an unwritable place is a usage error before any work."""
    path = Path(text)
    if text.endswith(("/", os.sep)) or path.is_dir():
        raise UsageError(f"--out {text} is a folder; this command writes one {suffix} file: "
                         f"name it (e.g. {Path(text) / ('out' + suffix)})")
    if path.suffix.lower() != suffix:
        raise UsageError(f"--out {text}: this command writes a {suffix} file; name it "
                         f"{path.with_suffix(suffix) if path.suffix else str(path) + suffix}")
    parent = path.parent
    if not parent.is_dir():
        raise UsageError(f"--out {text}: folder {parent} does not exist")
    try:  # a real probe: root passes os.access everywhere, /proc included
        tempfile.TemporaryFile(dir=parent).close()
    except OSError as exc:
        raise UsageError(f"--out {text}: cannot write in {parent}: {exc.strerror}") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"--out {text}: the file is not writable")
    return path


def cmd_scene(args: argparse.Namespace) -> int:
    from picksim.bench.figures import scene_figure, scene_title
    from picksim.outdir import write_atomic
    from picksim.sim.bullet import BulletSim
    from picksim.sim.dataset import render_scene

    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    config = _load_config(args.config)
    out = _output_file(args.out, ".png")
    with BulletSim(config.time_step) as sim:
        observation, facts = render_scene(sim, config, args.seed)
    title = f"{scene_title(args.seed, facts)}, {sum(facts['resamples'].values())} resampled drops"
    write_atomic(out, lambda tmp: scene_figure(observation, title, tmp))
    print(f"wrote {out} ({scene_title(args.seed, facts)}, settled in {facts['settle_steps']} "
          "steps)")
    return 0


def cmd_generate(args: argparse.Namespace) -> int:
    from picksim.sim.dataset import generate

    config = _load_config(args.config)
    paths = generate(Path(args.out), args.scenes, args.split, args.seed, config,
                     workers=args.workers, backend=_backend(args))
    for split, path in paths.items():
        print(f"{split}: {path}")
    return 0


# `picksim run`'s model options: flag -> option field. Each is refused where the model
# (or the latent's mode) does not read it, so that no flag is silently ignored.
RUN_OPTIONS = {"mode": "mode", "p": "p", "samples": "samples", "merge": "merge",
               "px": "bleed"}


def _run_spec(args: argparse.Namespace) -> RunSpec:
    """The RunSpec of `picksim run`: the options given, each checked to apply to --model."""
    from picksim.bench.registry import resolve
    from picksim.bench.run_options import field_names

    entry = resolve(args.model)
    given = {field: getattr(args, flag) for flag, field in RUN_OPTIONS.items()
             if getattr(args, flag) is not None}
    reads = field_names(entry.options)
    for flag, field in RUN_OPTIONS.items():
        if field in given and field not in reads:
            raise UsageError(f"--{flag} does not apply to --model {args.model}")
    if args.weights is not None and not entry.takes_weights:
        raise UsageError(f"--weights does not apply to --model {args.model}")
    if issubclass(entry.options, SampleOptions):
        SampleOptions.refuse_unread(set(given), given.get("mode", SampleOptions.mode))
    return RunSpec(model=args.model, options=entry.options(**given), erode=args.erode,
                   weights=args.weights, seed=args.seed, grasps=args.grasps)


def cmd_run(args: argparse.Namespace) -> int:
    from picksim.bench.harness import run
    from picksim.bench.results import format_table

    spec = _run_spec(args)
    out = Path(args.out)
    summary = run(spec, out, workers=args.workers, scene_config=_load_config(args.config),
                  backend=_backend(args), threads=args.threads,
                  cell_config=_load_cell(args.cell))
    print(format_table([summary]))
    print(f"records: {out / 'records.jsonl'}  summary: {out / 'summary.json'}")
    return 0


def _numbers(text: str, kind: type, name: str) -> tuple:
    try:
        return tuple(kind(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"{name} needs comma-separated numbers, got {text!r}") from None


def _names(text: str | None) -> list[str] | None:
    """A comma-separated list of names (--only, --models); None when not given."""
    return [n for n in text.split(",") if n] if text else None


def cmd_sensitivity(args: argparse.Namespace) -> int:
    from picksim.bench.sensitivity import format_sheet, sensitivity

    merges = _numbers(args.merge, float, "--merge")
    bleeds = _numbers(args.px, int, "--px")
    if any(not 0.0 <= q <= 1.0 for q in merges):
        raise UsageError(f"--merge values must lie in [0, 1], got {args.merge}")
    if any(px < 1 for px in bleeds):
        raise UsageError(f"--px values must be at least 1, got {args.px}")
    out = Path(args.out)
    doc = sensitivity(out, args.grasps, args.seed, args.workers, _load_config(args.config),
                      merges, bleeds, backend=_backend(args), threads=args.threads,
                      cell_config=_load_cell(args.cell))
    print(format_sheet(doc["rows"]))
    print(f"wrote {out / 'sensitivity.json'}, {out / 'sensitivity.md'}, "
          f"{out / 'sensitivity.png'}")
    return 0


def cmd_regress(args: argparse.Namespace) -> int:
    from picksim.bench.regress import format_verdicts, regress

    if args.update and not args.baseline:  # the shipped file is package data, not the user's
        raise UsageError("--update rewrites a baseline: name it with --baseline FILE (the "
                         "shipped one, in a clone: assets/baselines/dpr.json)")
    baseline = Path(args.baseline) if args.baseline else BASELINE
    verdicts, _ = regress(baseline, Path(args.out), _names(args.only), args.update,
                          _names(args.models), args.workers, args.resume,
                          backend=_backend(args), threads=args.threads,
                          cell=_load_cell(args.cell))
    if verdicts:
        print(format_verdicts(verdicts))
    print(f"wrote {Path(args.out) / 'regress.json'}"
          + (f" and the baseline {baseline}" if args.update else ""))
    if args.update:
        return 0
    failed = [v.name for v in verdicts if v.failed]
    print(f"regression in {', '.join(failed)}" if failed else "no regression")
    return 1 if failed else 0


def _recipe(args: argparse.Namespace):
    """The recipe `picksim train` follows: a shipped one by --model, or --recipe FILE."""
    from segmentation.recipes import RecipeError, load_recipe, named_recipe

    if (args.model is None) == (args.recipe is None):
        raise UsageError("give --model NAME (a shipped recipe) or --recipe FILE, one of them")
    try:
        return load_recipe(args.recipe) if args.recipe else named_recipe(args.model)
    except RecipeError as exc:
        raise UsageError(str(exc)) from None


def cmd_train(args: argparse.Namespace) -> int:
    from segmentation.checkpoint import CheckpointError
    from segmentation.data import DataError
    from segmentation.recipe_run import train_recipe
    from segmentation.recipes import RecipeError

    recipe = _recipe(args)
    if args.threads is not None and args.threads < 1:
        raise UsageError(f"--threads must be at least 1, got {args.threads}")
    overrides = {k: getattr(args, k) for k in ("iters", "batch", "lr")
                 if getattr(args, k) is not None}
    out = Path(args.out)
    try:
        model = train_recipe(recipe, Path(args.data), out, stage=args.stage, init=args.init,
                             overrides=overrides, threads=args.threads, seed=args.seed,
                             resume=args.resume, report=lambda line: print(line, flush=True))
    except (RecipeError, DataError, CheckpointError) as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {model} (log: {model.parent / 'train.jsonl'})")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    import torch

    from picksim.robot.gripper import CUP_RADIUS
    from segmentation.checkpoint import CheckpointError
    from segmentation.data import DataError
    from segmentation.eval_figures import write_report
    from segmentation.evaluate import evaluate
    from segmentation.heap import keep_freed_memory

    SampleOptions(p=args.p, samples=args.samples).validate()  # the checks of picksim run
    if args.mode and BUILTINS[args.model].options is not SampleOptions:
        raise UsageError("--mode applies to --model latent only")
    if args.threads is not None:
        if args.threads < 1:
            raise UsageError(f"--threads must be at least 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    keep_freed_memory()
    kind, weights, rule = eval_target(args.model, args.weights)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not os.access(out, os.W_OK):
            raise UsageError(f"cannot write to {out}")
        modes = (args.mode,) if args.mode else ("confidence", "union", "mean")
        doc = evaluate(Path(args.data), args.split, kind, out, weights, modes, args.p,
                       args.samples, args.seed, cup_radius_m=CUP_RADIUS,
                       **({"rule": rule} if rule else {}))
    except (DataError, CheckpointError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"cannot write {out}: {exc.strerror}") from None
    text, figures = write_report(doc, out)
    print(text)
    print(f"wrote {out / 'metrics.json'}, {out / 'tables.md'}, "
          + ", ".join(str(f) for f in figures))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from picksim.bench.results import compare

    print(compare([Path(d) for d in args.runs],
                  allow_protocol_mismatch=args.allow_protocol_mismatch))
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from picksim.bench.report import build_report

    out = _output_file(args.out, ".html")
    entries = build_report([Path(d) for d in args.runs], out, sample=args.sample)
    print(f"wrote {out} ({entries} gallery entries)")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from picksim.bench.replay import attempt_picture, replay, write_png

    path = _output_file(args.out or f"attempt_{args.attempt:05d}.png", ".png")
    replayed = replay(Path(args.run), args.attempt)
    write_png(path, attempt_picture(replayed))
    r = replayed.record
    if replayed.matches:
        print(f"attempt {args.attempt}: replay matches the record ({r['outcome']}, lifted "
              f"{r['lifted'] or 'none'}, {r['sealed_cups']} sealed cups); wrote {path}")
        return 0
    print(f"attempt {args.attempt}: replay DIFFERS from the record: "
          + "; ".join(replayed.differences) + f"; wrote {path}")
    return 1


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="picksim", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    scene = sub.add_parser("scene", help="picture of one tote scene")
    scene.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    scene.add_argument("--config", help=CONFIG_HELP)
    scene.add_argument("--out", default="scene.png", help="the PNG file to write")
    scene.set_defaults(func=cmd_scene)

    gen = sub.add_parser("generate", help="COCO-format data set of tote scenes")
    gen.add_argument("--scenes", type=int, required=True, help="how many tote scenes")
    gen.add_argument("--out", required=True, help="data set folder, made if missing; a rerun "
                     "resumes")
    gen.add_argument("--split", help="e.g. train=4198,val=463 (default 90 %% / 10 %%)")
    gen.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    gen.add_argument("--workers", type=int, default=1, help=WORKERS_HELP)
    gen.add_argument("--config", help=CONFIG_HELP)
    _add_backend(gen)
    gen.set_defaults(func=cmd_generate)

    run = sub.add_parser("run", help="the benchmark: pick with a model, print the robot table")
    run.add_argument("--model", required=True, help=builtin_help())
    run.add_argument("--mode", choices=list(LATENT_MODES),
                     help=f"latent: how its K samples become masks (default: {SampleOptions.mode})")
    run.add_argument("--p", type=float, help="latent, --mode confidence: confidence level of "
                     f"the masks, in (0, 1] (default: {SampleOptions.p})")
    run.add_argument("--samples", type=int, help="latent, --mode confidence or union: samples "
                     f"K (default: {SampleOptions.samples})")
    run.add_argument("--erode", type=int, default=0, help="erode every mask by N pixels")
    run.add_argument("--merge", type=float, help="oracle-merge: probability Q that a touching "
                     f"pair is merged (default: {MergeOptions.merge:g}, every pair)")
    run.add_argument("--px", type=int, help=f"oracle-bleed: pixels of bleed (default: "
                     f"{BleedOptions.bleed})")
    run.add_argument("--weights", help="maskrcnn, the latent models: a checkpoint of the "
                     "model's form (default: the shipped weights in assets/weights)")
    run.add_argument("--grasps", type=int, default=200, help="at least this many attempts")
    run.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    run.add_argument("--workers", type=int, default=2, help=WORKERS_HELP)
    _add_threads(run)
    run.add_argument("--config", help=CONFIG_HELP)
    run.add_argument("--cell", help=CELL_HELP)
    run.add_argument("--out", help="run folder, made if missing (default: runs/MODEL); a rerun "
                     "resumes")
    _add_backend(run)
    run.set_defaults(func=cmd_run)

    sen = sub.add_parser("sensitivity", help="the robot's response to perturbed oracles")
    sen.add_argument("--grasps", type=int, default=500, help="attempts per cell")
    sen.add_argument("--merge", default="0,0.1,0.25,0.5,1", help="merge probabilities Q")
    sen.add_argument("--px", default="1,2,4", help="bleeds in pixels")
    sen.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    sen.add_argument("--workers", type=int, default=2, help=WORKERS_HELP)
    _add_threads(sen)
    sen.add_argument("--config", help=CONFIG_HELP)
    sen.add_argument("--cell", help=CELL_HELP)
    sen.add_argument("--out", default="runs/sensitivity", help="sheet folder; a rerun resumes")
    _add_backend(sen)
    sen.set_defaults(func=cmd_sensitivity)

    reg = sub.add_parser("regress", help="CI check: double-pick rate and sealed cups against a "
                         "baseline; exit 1 on a regression")
    reg.add_argument("--baseline", help="baseline file (default: the shipped "
                     "assets/baselines/dpr.json)")
    reg.add_argument("--update", action="store_true",
                     help="rewrite the --baseline file from this run (atomically)")
    reg.add_argument("--only", help="comma-separated baseline models to check (default: "
                     "all of them)")
    reg.add_argument("--models", help="with --update: the models a new baseline holds, "
                     "e.g. oracle,maskrcnn,latent-p0.9,pkg.module:factory (default: the old "
                     "baseline's, or the standard runs)")
    reg.add_argument("--cell", help="with --update: JSON file of CellConfig overrides a new "
                     "baseline is made on (default: the old baseline's cell, or the protocol's)")
    reg.add_argument("--workers", type=int, default=2, help=WORKERS_HELP)
    _add_threads(reg)
    reg.add_argument("--out", default="runs/regress", help="run folders and regress.json")
    reg.add_argument("--resume", action="store_true",
                     help="go on from the runs in --out (default: start them over)")
    _add_backend(reg)
    reg.set_defaults(func=cmd_regress)

    tr = sub.add_parser("train", help="train a model by its recipe on a generated data set")
    tr.add_argument("--model", choices=recipe_names(), help="a shipped recipe "
                    "(assets/recipes/NAME.json): the model's architecture and training stages, "
                    "from what a clone holds (its card's history says how the shipped file "
                    "was made; default: none; this or --recipe)")
    tr.add_argument("--recipe", help="a recipe file of your own, in place of --model "
                    "(default: none)")
    tr.add_argument("--data", required=True, help="data set folder from picksim generate")
    tr.add_argument("--init", help="checkpoint the first stage starts from (default: the "
                    "recipe's)")
    tr.add_argument("--stage", help="train this stage of the recipe alone, from --init or the "
                    "stage before's model.pt (default: every stage in turn)")
    tr.add_argument("--iters", type=int, help="optimiser steps of every stage (default: the "
                    "recipe's)")
    tr.add_argument("--batch", type=int, help="images per step (default: the recipe's)")
    tr.add_argument("--lr", type=float, help="the learning rate (default: the recipe's)")
    tr.add_argument("--threads", type=int, help="torch threads (default: torch's choice)")
    tr.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    tr.add_argument("--out", help="training folder, made if missing (default: "
                    "runs/train-NAME; the stages before the last in OUT/stage-NAME)")
    tr.add_argument("--resume", action="store_true", help="go on from OUT/last.pt, and skip "
                    "the stages that are done")
    tr.set_defaults(func=cmd_train)

    ev = sub.add_parser("eval", help="data-set metrics: Tables II and III, double-pick plots")
    ev.add_argument("--data", required=True, help="data set folder from picksim generate")
    ev.add_argument("--split", default="val", help="the data set's split to evaluate")
    ev.add_argument("--model", choices=[e.name for e in BUILTINS.values() if e.evaluates],
                    required=True)
    ev.add_argument("--mode", choices=list(LATENT_MODES),
                    help="latent only; default: all three (and the p sweep)")
    ev.add_argument("--p", type=float, default=0.9, help="confidence level of the table's row")
    ev.add_argument("--samples", type=int, default=16, help="latent samples K")
    ev.add_argument("--weights", help="checkpoint (default: the shipped weights)")
    ev.add_argument("--seed", type=int, default=0, help=SEED_HELP)
    ev.add_argument("--threads", type=int, help="torch threads (default: torch's choice)")
    ev.add_argument("--out", default="runs/eval", help="evaluation folder, shared by models")
    ev.set_defaults(func=cmd_eval)

    comp = sub.add_parser("compare", help="robot table of several runs, with significance")
    comp.add_argument("runs", nargs="+", help="run folders; the first is the baseline")
    comp.add_argument("--allow-protocol-mismatch", action="store_true",
                      help="compare runs made under different protocol versions")
    comp.set_defaults(func=cmd_compare)

    rep = sub.add_parser("report", help="HTML report: summary and a gallery of failures")
    rep.add_argument("runs", nargs="+", help="run folders")
    rep.add_argument("--out", default="report.html", help="the HTML file to write")
    rep.add_argument("--sample", type=int, default=6, help="misses and singles shown per run")
    rep.set_defaults(func=cmd_report)

    rpl = sub.add_parser("replay", help="re-simulate one recorded attempt and draw it")
    rpl.add_argument("run", help="run folder")
    rpl.add_argument("--attempt", type=int, required=True, help="0-based attempt number")
    rpl.add_argument("--out", help="the PNG file to write (default: attempt_NNNNN.png, the "
                     "attempt's number)")
    rpl.set_defaults(func=cmd_replay)
    return parser


# The commands whose --out is a folder of several files (the others write one file).
FOLDER_OUTPUTS = {"generate": None, "run": "runs/{model}", "sensitivity": None,
                  "regress": None, "train": "runs/train-{model}", "eval": None}


def _default_out(args: argparse.Namespace) -> str:
    """A folder command's --out when not given (train by --recipe: the file's name)."""
    model = getattr(args, "model", None) or Path(getattr(args, "recipe", None) or "").stem
    return FOLDER_OUTPUTS[args.command].format(model=model)


def _first_missing(folder: Path) -> Path | None:
    """The outermost folder of `folder`'s path that does not exist yet (None: all do)."""
    missing = None
    for path in (folder, *folder.parents):
        if path.exists():
            break
        missing = path
    return missing


def _remove_if_empty(top: Path) -> None:
    """Remove `top` if nothing but empty folders lies under it: a failed command leaves
    no empty output folder behind, and never touches a file."""
    if top.is_dir() and not any(p.is_file() or p.is_symlink() for p in top.rglob("*")):
        for path in sorted(top.rglob("*"), key=lambda p: len(p.parts), reverse=True):
            path.rmdir()
        top.rmdir()


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    made = None
    if args.command in FOLDER_OUTPUTS:
        if args.out is None:
            args.out = _default_out(args)
        made = _first_missing(Path(args.out))
    try:
        return args.func(args)
    except (UsageError, OSError) as exc:
        if made is not None:
            _remove_if_empty(made)
        if isinstance(exc, OSError):  # a file system's refusal: name the path, one line
            exc = f"cannot use {exc.filename or 'a file'}: {exc.strerror or exc}"
        print(f"picksim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("picksim: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
