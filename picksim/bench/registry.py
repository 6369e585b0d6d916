"""Every model a run may name: the built-ins, and a user's own, by import path or plug-in.

One entry says how to build the segmenter (or, for a model that picks its grasps itself
from the images, that policy: `plans`), its label in tables, which shipped weights it
loads when no --weights is given, and whether `picksim eval` has rows for it. The CLI,
`picksim run`, `picksim eval`, `picksim regress` and replay all read this registry, so a
new built-in model is one entry here. A user's model enters without editing picksim:

- `--model pkg.module:factory`, imported with the working folder on the path (as
  uvicorn and gunicorn do), or
- an entry point in the group `picksim.segmenters` of an installed package, named by the
  entry point's name.

Either way `factory(spec)` receives the run's `RunSpec` (its seed and weights, and in
`spec.options` the p, samples, merge and bleed given) and returns a `Segmenter`: anything
with `predict(observation) -> Prediction`. `make_policy` turns a run's spec into the
`picksim.bench.policy.Policy` that plays it.

Kept free of heavy imports: the parser reads the names before anything is loaded.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import importlib.metadata
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from picksim.bench.run_options import (
    BleedOptions,
    MergeOptions,
    NoOptions,
    PluginOptions,
    SampleOptions,
)
from picksim.errors import UsageError
from picksim_assets import WEIGHTS_DIR
from segmentation.zoo import zoo

if TYPE_CHECKING:
    from picksim.bench.policy import Policy
    from picksim.bench.runspec import RunSpec
    from picksim.bench.segmenter import Segmenter

PLUGIN_GROUP = "picksim.segmenters"


@dataclass(frozen=True)
class ModelEntry:
    """How one model is built and named."""

    name: str
    help: str
    build: Callable[[RunSpec], Segmenter]
    label: Callable[[RunSpec], str] = lambda spec: spec.model
    # The class of the run options it reads (picksim.bench.run_options), RunSpec.options.
    options: type = NoOptions
    weights: str | None = None  # file in assets/weights loaded when no --weights is given
    evaluates: bool = False  # `picksim eval` has rows (Tables II and III) for it
    # The model picks its grasps itself, from the images (no masks, no planner): `build`
    # gives a `picksim.bench.policy.Policy`.
    plans: bool = False

    @property
    def takes_weights(self) -> bool:
        """--weights applies: a built-in with shipped weights, or a user's model (whose
        factory says what its --weights means)."""
        return self.weights is not None or self.options is PluginOptions

    def weights_path(self, given: str | None) -> Path:
        """The checkpoint a run of this model loads; a usage error when it is missing."""
        path = Path(given) if given else WEIGHTS_DIR / str(self.weights)
        if not path.is_file():
            raise UsageError(f"no weights for --model {self.name}: {path} does not exist "
                             "(pass --weights FILE, or run --model oracle)")
        return path


def _load(entry_name: str, spec: RunSpec, kind: str | None = None) -> Any:
    """The model of an entry's weights (or --weights), of `kind` (default: the name)."""
    return _load_with_config(entry_name, spec, kind)[0]


def _load_with_config(entry_name: str, spec: RunSpec, kind: str | None = None
                      ) -> tuple[Any, Any]:
    from segmentation.checkpoint import CheckpointError, load

    try:
        model, config, _ = load(BUILTINS[entry_name].weights_path(spec.weights),
                                kind or entry_name)
    except CheckpointError as exc:
        raise UsageError(f"cannot load --weights: {exc}") from None
    return model, config


def _oracle(spec: RunSpec) -> Segmenter:
    from picksim.bench.segmenter import OracleSegmenter

    return OracleSegmenter()


def _perturbed(kind: str) -> Callable[[RunSpec], Segmenter]:
    def build(spec: RunSpec) -> Segmenter:
        from picksim.bench.perturb import PerturbedOracle

        # MergeOptions, BleedOptions or none (split): their fields are its arguments
        options = spec.resolved().options
        return PerturbedOracle(kind, seed=spec.seed, **dataclasses.asdict(options))
    return build


def _maskrcnn(name: str) -> Callable[[RunSpec], Segmenter]:
    def build(spec: RunSpec) -> Segmenter:
        from segmentation.segmenter import MaskRCNNSegmenter

        return MaskRCNNSegmenter(_load(name, spec, "maskrcnn"))
    return build


def _grasp_fcn(spec: RunSpec) -> Any:
    import torch

    from picksim.bench.learned_policy import LearnedGraspPolicy

    return LearnedGraspPolicy(BUILTINS["grasp-fcn"].weights_path(spec.weights),
                              threads=torch.get_num_threads())  # as make_segmenter set them


# Each latent model of the zoo: the form its checkpoint must be
# (segmentation.latent_build.form_of) and the rule its samples are merged by
# (segmentation.inference: "reference" the authors' implementation's, "text" this
# project's reading of the paper).
LATENT_FORMS = {e.name: (e.form, e.sample_rule) for e in zoo().values() if e.kind == "latent"}
# The model that runs each form: the first name of that form above.
FORM_OWNERS = {form: name for name, (form, _) in reversed(LATENT_FORMS.items())}


def latent_rule(name: str) -> Any:
    """The sample rule (segmentation.inference.SampleRule) of a latent model of the registry."""
    from segmentation.inference import REFERENCE_RULE, TEXT_RULE

    return REFERENCE_RULE if LATENT_FORMS[name][1] == "reference" else TEXT_RULE


def check_form(name: str, config: Any) -> None:
    """A usage error unless a latent checkpoint's config is the form --model `name` is."""
    from segmentation.latent_build import form_of

    form, found = LATENT_FORMS[name][0], form_of(config)
    if found != form:
        owner = FORM_OWNERS.get(found)
        raise UsageError(f"--weights holds a latent model of the {found} form, not the {form} "
                         f"form of --model {name}" + (f"; run it as --model {owner}"
                                                      if owner else ""))


def eval_target(name: str, weights: str | None) -> tuple[str, Path | None, Any]:
    """What `picksim eval --model NAME` evaluates: the checkpoint kind ("oracle",
    "maskrcnn" or "latent"), the checkpoint (its shipped weights, or `weights`) and a
    latent model's sample rule; a usage error when the file is missing or of another form."""
    from segmentation.checkpoint import CheckpointError, load

    entry = BUILTINS[name]
    if not entry.weights:
        return name, None, None
    path = entry.weights_path(weights)
    if name not in LATENT_FORMS:
        return zoo()[name].kind, path, None
    try:
        check_form(name, load(path, "latent")[1])
    except CheckpointError as exc:
        raise UsageError(str(exc)) from None
    return "latent", path, latent_rule(name)


def latent_segmenter(name: str, spec: RunSpec, rule: Any = None) -> Segmenter:
    """The segmenter of a latent model of the registry: its shipped weights (or --weights
    of its form), K samples merged by --mode under its sample rule, or under `rule` (a
    lab plug-in's ablation of the rule alone: the same model and samples)."""
    from segmentation.segmenter import LatentSegmenter

    model, config = _load_with_config(name, spec, "latent")
    check_form(name, config)
    o = spec.resolved().options
    return LatentSegmenter(model, o.mode, o.p, o.samples, seed=spec.seed,
                           rule=latent_rule(name) if rule is None else rule)


def _latent(name: str) -> Callable[[RunSpec], Segmenter]:
    return functools.partial(latent_segmenter, name)


def _latent_label(name: str) -> Callable[[RunSpec], str]:
    def label(spec: RunSpec) -> str:
        o = spec.resolved().options
        text = f"{name} {o.mode}" + (f" p={o.p:g}" if o.mode == "confidence" else "")
        return text + f" K={o.samples}"
    return label


# The zoo's trained models (segmentation.zoo, one file per model), the baseline first.
ZOO_ORDER = sorted(zoo().values(), key=lambda e: (e.kind != "maskrcnn", e.name))
BUILTINS: dict[str, ModelEntry] = {e.name: e for e in (
    ModelEntry("oracle", "ground-truth masks of the visible surface (the physics floor)",
               _oracle, evaluates=True),
    *(ModelEntry(e.name, e.summary, _maskrcnn(e.name), weights=e.weights,
                 evaluates=e.evaluates) for e in ZOO_ORDER if e.kind == "maskrcnn"),
    *(ModelEntry(e.name, e.summary, _latent(e.name), _latent_label(e.name), weights=e.weights,
                 evaluates=e.evaluates, options=SampleOptions)
      for e in ZOO_ORDER if e.kind == "latent"),
    *(ModelEntry(e.name, e.summary, _grasp_fcn, weights=e.weights, plans=True)
      for e in ZOO_ORDER if e.kind == "grasp_fcn"),
    ModelEntry("oracle-merge", "ground truth with touching pairs merged (probability "
               "--merge)", _perturbed("merge"),
               lambda s: f"oracle-merge q={s.resolved().options.merge:g}",
               options=MergeOptions),
    ModelEntry("oracle-bleed", "ground truth grown --px pixels over its neighbours",
               _perturbed("bleed"),
               lambda s: f"oracle-bleed {s.resolved().options.bleed}px",
               options=BleedOptions),
    ModelEntry("oracle-split", "ground truth with every bag cut in two",
               _perturbed("split")),
)}


def _checked(factory: Callable[[RunSpec], Any], name: str) -> Callable[[RunSpec], Segmenter]:
    """A plug-in's factory, with what it returns checked to be a segmenter."""
    def build(spec: RunSpec) -> Segmenter:
        try:
            segmenter = factory(spec)
        except UsageError:
            raise
        except Exception as exc:  # a user's factory failing is bad input to this run
            raise UsageError(f"--model {name}: the factory failed: "
                             f"{type(exc).__name__}: {exc}") from None
        if not callable(getattr(segmenter, "predict", None)):
            raise UsageError(f"--model {name} returned a {type(segmenter).__name__}, which "
                             "has no predict(observation) method")
        return segmenter
    return build


def _import_factory(name: str) -> Callable[[RunSpec], Any]:
    module_name, _, attribute = name.partition(":")
    if not module_name or not attribute:
        raise UsageError(f"--model {name!r}: an import path is written pkg.module:factory")
    if os.getcwd() not in sys.path:  # `picksim` is a script: its folder, not cwd, is on the path
        sys.path.insert(0, os.getcwd())
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UsageError(f"--model {name}: cannot import {module_name}: {exc}") from None
    factory = getattr(module, attribute, None)
    if not callable(factory):
        raise UsageError(f"--model {name}: {module_name} has no callable {attribute}")
    return factory


def _entry_point(name: str) -> Callable[[RunSpec], Any] | None:
    for point in importlib.metadata.entry_points(group=PLUGIN_GROUP):
        if point.name == name:
            try:
                return point.load()
            except Exception as exc:  # a broken plug-in package is bad input, not a crash
                raise UsageError(f"--model {name}: cannot load entry point {point.value}: "
                                 f"{type(exc).__name__}: {exc}") from None
    return None


def resolve(name: str) -> ModelEntry:
    """The entry of a built-in name, an import path, or an installed plug-in's name."""
    return BUILTINS[name] if name in BUILTINS else _plugin(name)


@functools.cache
def _plugin(name: str) -> ModelEntry:
    """A user's model, imported once per process (records ask for its label each)."""
    factory = _import_factory(name) if ":" in name else _entry_point(name)
    if factory is None:
        plugins = sorted(p.name for p in importlib.metadata.entry_points(group=PLUGIN_GROUP))
        raise UsageError(f"unknown model {name!r}; choose from {', '.join([*BUILTINS, *plugins])}"
                         " or give pkg.module:factory")
    return ModelEntry(name, "a user's model", _checked(factory, name),
                      options=PluginOptions)


def make_segmenter(spec: RunSpec, threads: int | None = None) -> Segmenter:
    """The segmenter a run asks for, its torch threads in this process set first
    (`threads`, else OMP_NUM_THREADS, else 1: `picksim.threads`); a missing checkpoint or a
    broken plug-in is a usage error."""
    from picksim.threads import set_torch_threads

    set_torch_threads(threads)
    spec = spec.resolved()
    return resolve(spec.model).build(spec)


def make_policy(spec: RunSpec, threads: int | None = None) -> Policy:
    """What picks a run's grasps: the planner on the model's masks (eroded by the run's
    `erode`), or a model that plans itself (`ModelEntry.plans`)."""
    from picksim.bench.policies import SegmentationPolicy
    from picksim.robot.planner import GraspPlanner, PlannerConfig

    built = make_segmenter(spec, threads)
    if resolve(spec.model).plans:
        return built
    return SegmentationPolicy(built, GraspPlanner(PlannerConfig(erode_px=spec.erode)))


def builtin_help() -> str:
    """The --model help: each built-in with what it is."""
    return "; ".join(f"{e.name}: {e.help}" for e in BUILTINS.values()) + \
        "; or pkg.module:factory, or an installed picksim.segmenters plug-in"
