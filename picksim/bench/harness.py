"""The benchmark run: a segmentation policy picking over the gymnasium env, episode after
episode, one JSONL record per grasp attempt, resumable, the same with any worker count.

Episodes are numbered 0, 1, 2, ...; episode e resets the env with a seed derived from
(run seed, e) and is run whole. A run takes whole episodes in that order until it has at
least `grasps` attempts, so its records do not depend on how many workers made them.
Records of an episode are appended together, the last one marked `final`; a rerun keeps
the finished episodes and drops a torn or unfinished one, then goes on from there.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from picksim import __version__
from picksim.bench.diagnosis import attempt_truth
from picksim.bench.env import TotePickEnv
from picksim.bench.registry import resolve
from picksim.bench.results import read_records, summarize
from picksim.bench.runspec import RunSpec
from picksim.bench.segmenter import Segmenter
from picksim.config import SceneConfig
from picksim.errors import UsageError
from picksim.outdir import claim_folder, holds, write_atomic
from picksim.robot.cell import CellConfig
from picksim.robot.gripper import CUPS, Grasp
from picksim.robot.planner import GraspPlanner, PlannerConfig
from picksim.seeds import child_seed
from picksim.sim.observation import Observation
from picksim.threads import set_torch_threads, torch_threads
from picksim.workers import LOCAL, Backend, WorkerPool, check_workers


def make_segmenter(spec: RunSpec, threads: int | None = None) -> Segmenter:
    """The segmenter a run asks for, its torch threads in this process set first
    (`threads`, else OMP_NUM_THREADS, else 1: `picksim.threads`); a missing checkpoint or a
    broken plug-in is a usage error. Policies in the env build theirs here too."""
    set_torch_threads(threads)
    return resolve(spec.model).build(spec)


class SegmentationPolicy:
    """Observation -> grasp through a segmenter and the planner."""

    def __init__(self, segmenter: Segmenter, planner: GraspPlanner) -> None:
        self.segmenter, self.planner = segmenter, planner

    def __call__(self, observation: Observation, avoid: tuple[tuple[float, float], ...]
                 ) -> tuple[Grasp | None, dict[str, float], dict[str, Any]]:
        t0 = time.perf_counter()
        prediction = self.segmenter.predict(observation)
        t1 = time.perf_counter()
        grasp = self.planner.plan(observation, prediction, avoid)
        timings = {"segment": t1 - t0, "plan": time.perf_counter() - t1}
        return grasp, timings, attempt_truth(observation, prediction, grasp)


def grasp_policy(spec: RunSpec, threads: int | None = None
                 ) -> Callable[[Observation, tuple[tuple[float, float], ...]],
                               tuple[Grasp | None, dict[str, float], dict[str, Any]]]:
    """What picks a run's grasps: the planner on the model's masks, or a model that plans
    itself (`ModelEntry.plans`)."""
    built = make_segmenter(spec, threads)
    if resolve(spec.model).plans:
        return built
    return SegmentationPolicy(built, GraspPlanner(PlannerConfig(erode_px=spec.erode)))


def episode_seed(seed: int, episode: int) -> int:
    """The tote seed of an episode (data sets draw theirs from another stream)."""
    return child_seed(seed, episode)


def grasp_action(grasp: Grasp | None) -> dict[str, np.ndarray]:
    """The env action of a grasp; no grasp is an attempt with every valve closed (a miss)."""
    if grasp is None:
        return {"pose": np.zeros(3, np.float32), "cups": np.zeros(CUPS, np.int8)}
    return {"pose": np.array([grasp.x, grasp.y, grasp.yaw], np.float32),
            "cups": np.array(grasp.cups, np.int8)}


def run_episode(env: TotePickEnv, policy: Callable, spec: RunSpec, episode: int
                ) -> list[dict[str, Any]]:
    """All attempts of one episode: until the tote is empty, max_picks, or the misses rule.

    After a miss the tote is unchanged and a deterministic planner would try the same grasp
    again, so the policy skips the masks of the grasps that failed since the last pick.
    """
    _, info = env.reset(seed=episode_seed(spec.seed, episode))
    records, failed, misses = [], [], 0
    for step in range(spec.max_picks):
        t0 = time.perf_counter()
        grasp, timings, truth = policy(env.observation, tuple(failed))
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
            "model": spec.label, "grasp": None if grasp is None else dataclasses.asdict(grasp),
            "truth": truth,
            "outcome": outcome["outcome"], "lifted": outcome["lifted"],
            "sealed_cups": outcome["sealed_cups"], "failure": outcome["failure"],
            "cups": outcome["cups"], "reward": reward, "bags_left": info["bags_left"],
            "timings": {**timings, **env.last_timings,
                        "attempt": time.perf_counter() - t0}, "final": False})
        if terminated or misses >= spec.max_misses_in_a_row:
            break
    records[-1]["final"] = True
    return records


_worker: dict[str, Any] = {}


def _init_worker(spec: RunSpec, scene_config: SceneConfig, cell_config: CellConfig,
                 threads: int) -> None:
    _worker["spec"] = spec
    _worker["env"] = TotePickEnv(scene_config, cell_config)
    _worker["policy"] = grasp_policy(spec, threads)


def _run_one(episode: int) -> list[dict[str, Any]]:
    return run_episode(_worker["env"], _worker["policy"], _worker["spec"], episode)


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
    with WorkerPool(_init_worker, (spec, scene_config, cell_config, threads), workers,
                    backend) as pool:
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
                for episode in pool.map(_run_one, itertools.count(next_episode)):
                    handle.write("".join(json.dumps(r) + "\n" for r in episode))
                    handle.flush()
                    records.extend(episode)
                    bar.total = max(bar.total, len(records))  # the last episode runs whole
                    bar.update(len(episode))
                    if len(records) >= spec.grasps:
                        break
    return records
