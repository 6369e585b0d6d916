"""The episode loop, and the benchmark run built on it: a policy
(`picksim.bench.policy.Policy`) picking over the gymnasium env, episode after episode, one
JSONL record per grasp attempt, resumable, the same with any worker count. `play` and
`score` play any policy on fixed seeds by the same loop (the policy table).

Episodes are numbered 0, 1, 2, ...; episode e resets the env with a seed derived from
(run seed, e) and is run whole. A run takes whole episodes in that order until it has at
least `grasps` attempts, so its records do not depend on how many workers made them.
Records of an episode are appended together, the last one marked `final`; a rerun keeps
the finished episodes and drops a torn or unfinished one, then goes on from there.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from tqdm import tqdm

from picksim import __version__
from picksim.bench.env import TotePickEnv
from picksim.bench.policy import Policy, Rules, grasp_action
from picksim.bench.registry import make_policy as make_named_policy
from picksim.bench.registry import resolve
from picksim.bench.results import read_records, summarize
from picksim.bench.runspec import RunSpec
from picksim.bench.stats import mean_interval, wilson_interval
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.outdir import claim_folder, holds, write_atomic
from picksim.robot.cell import CellConfig
from picksim.robot.planner import PlannerConfig
from picksim.seeds import child_seed
from picksim.threads import torch_threads
from picksim.workers import LOCAL, Backend, WorkerPool, check_workers


def episode_seed(seed: int, episode: int) -> int:
    """The tote seed of an episode (data sets draw theirs from another stream)."""
    return child_seed(seed, episode)


def play_episode(env: TotePickEnv, policy: Policy, episode: int, rules: Rules,
                 label: str = "policy") -> list[dict[str, Any]]:
    """All attempts of one tote: until it is empty, `max_picks`, or the misses rule; one
    record per attempt, the last one marked `final`.

    After a miss the tote is unchanged and a deterministic policy would try the same grasp
    again, so it is given the places of the grasps that failed since the last pick.
    """
    tote_seed = episode_seed(rules.seed, episode)
    _, info = env.reset(seed=tote_seed)
    policy.reset(tote_seed)
    records, failed, misses = [], [], 0
    for step in range(rules.max_picks):
        t0 = time.perf_counter()
        decision = policy.act(env.observation, tuple(failed), env)
        grasp = decision.grasp
        _, reward, terminated, _, info = env.step(grasp_action(grasp))
        outcome = info["outcome"]
        missed = outcome["outcome"] == "miss"
        misses = misses + 1 if missed else 0
        if missed and grasp is not None:
            failed.append((grasp.x, grasp.y))
        elif not missed:
            failed.clear()
        records.append({
            "episode": episode, "step": step, "scene_seed": info["scene_seed"],
            "model": label, "grasp": None if grasp is None else dataclasses.asdict(grasp),
            "truth": decision.truth,
            "outcome": outcome["outcome"], "lifted": outcome["lifted"],
            "sealed_cups": outcome["sealed_cups"], "failure": outcome["failure"],
            "cups": outcome["cups"], "reward": reward, "bags_left": info["bags_left"],
            "timings": {**decision.timings, **env.last_timings,
                        "attempt": time.perf_counter() - t0}, "final": False})
        if terminated or misses >= rules.max_misses_in_a_row:
            break
    records[-1]["final"] = True
    return records


_worker: dict[str, Any] = {}


def _init_worker(make_policy: Callable[[], Policy], scene_config: SceneConfig,
                 cell_config: CellConfig, rules: Rules, label: str) -> None:
    _worker.update(env=TotePickEnv(scene_config, cell_config), policy=make_policy(),
                   rules=rules, label=label)


def _play(episode: int) -> list[dict[str, Any]]:
    return play_episode(_worker["env"], _worker["policy"], episode, _worker["rules"],
                        _worker["label"])


def play(make_policy: Callable[[], Policy], steps: int, rules: Rules | None = None,
         scene: SceneConfig | None = None, cell: CellConfig | None = None, workers: int = 1,
         backend: Backend = LOCAL, label: str = "policy") -> Iterator[list[dict[str, Any]]]:
    """Episodes 0, 1, ... of `make_policy()`'s policy (a picklable factory: each worker
    builds its own), each episode's records in order, until at least `steps` attempts."""
    if steps < 1:
        raise UsageError(f"steps must be at least 1, got {steps}")
    made = 0
    with WorkerPool(_init_worker, (make_policy, scene or SceneConfig(), cell or CellConfig(),
                                   rules or Rules(), label), workers, backend) as pool:
        for records in pool.map(_play, itertools.count()):
            yield records
            made += len(records)
            if made >= steps:
                return


def score(records: list[dict[str, Any]]) -> dict[str, Any]:
    """A policy's row: mean reward (t interval), single, double (Wilson) and miss rates,
    sealed cups per lift."""
    n = len(records)
    outcomes = [r["outcome"] for r in records]
    reward, reward_lo, reward_hi = mean_interval([r["reward"] for r in records])
    cups, cups_lo, cups_hi = mean_interval([r["sealed_cups"] for r in records if r["lifted"]])
    doubles = outcomes.count("double")
    return {"attempts": n, "episodes": len({r["episode"] for r in records}),
            "mean_reward": reward, "reward_ci95": [reward_lo, reward_hi],
            "single_rate": outcomes.count("single") / n, "double_picks": doubles,
            "dpr": doubles / n, "dpr_ci95": list(wilson_interval(doubles, n)),
            "miss_rate": outcomes.count("miss") / n,
            "mean_sealed_cups": None if math.isnan(cups) else cups,
            "sealed_cups_ci95": None if math.isnan(cups) else [cups_lo, cups_hi]}


def _run_settings(stored: Any) -> dict[str, Any]:
    """A stored "run" in the nested form, less its length (a rerun may ask for more grasps
    and go on); a flat one of protocol 2.4 and older read as its nested form (those folders
    resume), one that is no spec at all left as it is (it then matches nothing)."""
    try:
        stored = RunSpec.from_dict(stored).to_dict()
    except (UsageError, TypeError, AttributeError):
        pass
    return {k: v for k, v in stored.items() if k != "grasps"} if isinstance(stored, dict) \
        else stored


def _comparable_to(request: dict[str, Any]) -> Callable[[dict[str, Any]], dict[str, Any]]:
    """How a folder's stored settings are compared with this run's: the run less its
    length, and less the weights' digest where the folder predates it (runs made before it
    was kept)."""
    def view(settings: dict[str, Any]) -> dict[str, Any]:
        settings = {**settings, "run": _run_settings(settings.get("run", {}))}
        return settings if "weights_digest" in settings else {
            **settings, "weights_digest": request.get("weights_digest")}
    return view


def weights_digest(spec: RunSpec) -> str | None:
    """The content hash of the checkpoint a built-in model loads (None for models without
    one, and for plug-ins, whose --weights means what their factory says), so that a run
    folder never mixes records of two weight files of one name."""
    entry = resolve(spec.model)
    if not entry.weights:
        return None
    from segmentation.digest import weights_key

    return weights_key(entry.weights_path(spec.weights))


def run(spec: RunSpec, out: Path, workers: int = 1, scene_config: SceneConfig | None = None,
        progress: bool = True, backend: Backend = LOCAL, threads: int | None = None,
        cell_config: CellConfig | None = None) -> dict[str, Any]:
    """Run (or finish) a benchmark run in `out` on a tote (`scene_config`) and a cell
    (`cell_config`), the protocol's by default; returns its summary. Each worker runs
    `threads` torch threads (`picksim.threads.torch_threads`: default 1)."""
    spec.validate()
    check_workers(workers, backend)
    threads = torch_threads(threads)
    scene_config = scene_config or SceneConfig()
    cell_config = cell_config or CellConfig()
    config = {"run": spec.to_dict(), "scene": scene_config.to_dict(),
              "cell": cell_config.to_dict(),
              "planner": dataclasses.asdict(PlannerConfig(erode_px=spec.erode)),
              "version": __version__, "weights_digest": weights_digest(spec)}
    request = json.loads(json.dumps(config))
    out = Path(out)
    start = time.perf_counter()
    records = _finished_records(out, request, spec.grasps)
    if records is None:
        records = _run_episodes(spec, out, request, workers, scene_config, cell_config,
                                threads, backend, progress)
    summary = summarize(records, spec.label, spec.seed, config)
    summary["wall_s_this_invocation"] = time.perf_counter() - start
    write_atomic(out / "summary.json", (json.dumps(summary, indent=2) + "\n").encode())
    return summary


def _finished_records(out: Path, request: dict[str, Any], grasps: int
                      ) -> list[dict[str, Any]] | None:
    """The records of a folder that already holds this run with at least `grasps`
    attempts, read without touching it; None where there is work (or a usage error) for
    `_run_episodes`. A finished run resumed (robot tables and trade-offs gather many)
    starts no workers."""
    if not holds(out, "run.json", request, comparable=_comparable_to(request)):
        return None  # claim_folder makes, resumes or refuses it
    records, dirty = read_records(out / "records.jsonl")
    return records if not dirty and len(records) >= grasps else None


def _run_episodes(spec: RunSpec, out: Path, request: dict[str, Any], workers: int,
                  scene_config: SceneConfig, cell_config: CellConfig, threads: int,
                  backend: Backend, progress: bool) -> list[dict[str, Any]]:
    """Claim the folder and play episodes until it holds `spec.grasps` attempts. The
    workers start (import torch, load the model) while this process goes on; their check
    fails on bad weights or a broken plug-in before the folder is touched."""
    make_policy = functools.partial(make_named_policy, spec, threads)
    with WorkerPool(_init_worker, (make_policy, scene_config, cell_config, spec.rules,
                                   spec.label), workers, backend) as pool:
        pool.check()
        claim_folder(out, "run.json", request, "output folder",
                     comparable=_comparable_to(request))
        log = out / "records.jsonl"
        records, dirty = read_records(log)
        if dirty:  # drop a torn line or an unfinished episode, atomically
            write_atomic(log, "".join(json.dumps(r) + "\n" for r in records).encode())
        next_episode = max((r["episode"] for r in records), default=-1) + 1
        if len(records) < spec.grasps:
            with open(log, "a") as handle, tqdm(total=spec.grasps, initial=len(records),
                                                unit="grasp", disable=not progress) as bar:
                for episode in pool.map(_play, itertools.count(next_episode)):
                    handle.write("".join(json.dumps(r) + "\n" for r in episode))
                    handle.flush()
                    records.extend(episode)
                    bar.total = max(bar.total, len(records))  # the last episode runs whole
                    bar.update(len(episode))
                    if len(records) >= spec.grasps:
                        break
    return records
