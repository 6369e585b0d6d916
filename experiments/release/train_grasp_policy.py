"""Train the learned grasp policy (`picksim.bench.learned_policy`) from env rollouts.

    python experiments/release/train_grasp_policy.py --data DIR --out DIR
        [--recipe assets/recipes/grasp-fcn.json] [--episodes N] [--iters N] [--batch N]
        [--lr X] [--seed N] [--workers 2] [--threads 2] [--ship]

The schedule is the zoo's file of the policy, `assets/recipes/grasp-fcn.json` (150
rollouts of seed 101; 4000 steps of 4 at 1e-3; the net 32 wide): the flags override it.

Three stages, each resumable (a rerun skips what is on disk):
1. Rollouts: the benchmark's planner on the oracle's masks plays `--episodes` totes of
   seed `--seed` in the env (held out from the tables' seed 0); at every step the
   observation's colour and height and its dense cup labels (`grasp_labels.cup_labels`:
   the oracle planner's choice at every placement) go to DIR/episode_NNNNN.npz.
   Imitation of the oracle planner, not outcome labels: one rollout labels every one of
   the 115,200 placements of a step, where an outcome labels the one grasp tried, and
   the oracle's choices never double-pick.
2. Training: binary cross-entropy on every cup of every placement whose plate keeps off
   the walls, AdamW at a constant rate, falling linearly to nothing over the last quarter
   of the steps; the last 10 % of the episodes held out for validation; a checkpoint
   (OUT/last.pt) every 200 steps and at the end.
3. `--ship`: the net and its card to assets/weights/grasp_fcn.{pt,json}.
The validation metric is the placement regret: the cups the oracle planner would open at
the net's best placement against the most it could open anywhere, over the held-out steps.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from picksim.bench.env import MAX_HEIGHT, TotePickEnv
from picksim.bench.grasp_labels import cup_labels, plate_masks
from picksim.bench.grasp_net import GraspQualityNet, image_tensor
from picksim.bench.harness import episode_seed, play_episode
from picksim.bench.learned_policy import SHIPPED
from picksim.bench.policy import Avoid, Decision, Policy, Rules
from picksim.bench.registry import make_policy
from picksim.bench.runspec import RunSpec
from picksim.config import SceneConfig
from picksim.errors import UsageError, run_script
from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import provenance, repository_path
from picksim.sim.fusion import TopDownGrid
from picksim.sim.observation import Observation
from picksim.threads import set_torch_threads
from picksim.workers import ordered_map
from picksim_assets import RECIPES_DIR

RECIPE = RECIPES_DIR / "grasp-fcn.json"
CHECKPOINT_EVERY = 200
VAL_SHARE = 0.1
DECAY_FROM = 0.75


@dataclass(frozen=True)
class GraspRecipe:
    """The policy's zoo file: the net's shape, the rollouts, and its one training stage."""

    model: dict[str, int]  # GraspQualityNet's yaws, cups, width
    episodes: int
    seed: int  # the rollouts' totes and the batches
    iters: int
    batch: int
    lr: float


def read_recipe(path: Path) -> GraspRecipe:
    """The grasp recipe at `path`; a UsageError naming the first problem."""
    try:
        doc = json.loads(path.read_text())
        (stage,) = doc["stages"]
        recipe = GraspRecipe(dict(doc["model"]), doc["rollouts"]["episodes"],
                             doc["rollouts"]["seed"], stage["iters"], stage["batch"],
                             float(stage["lr"]))
    except OSError as exc:
        raise UsageError(f"--recipe {path}: cannot read it ({exc.strerror})") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"--recipe {path}: not a grasp recipe (model, rollouts and one "
                         f"stage of iters, batch, lr): {exc!r}") from None
    if doc.get("kind") != "grasp_fcn":
        raise UsageError(f"--recipe {path}: kind {doc.get('kind')!r} is not grasp_fcn")
    if set(recipe.model) - {"yaws", "cups", "width"}:
        raise UsageError(f"--recipe {path}: model takes yaws, cups and width")
    return recipe


class Recorder:
    """Wraps a policy and keeps, before each action, what the net will be trained on."""

    def __init__(self, inner: Policy) -> None:
        self.inner, self.samples = inner, []

    def reset(self, tote_seed: int) -> None:
        self.inner.reset(tote_seed)

    def act(self, observation: Observation, avoid: Avoid, env: TotePickEnv) -> Decision:
        height = np.clip(observation.height, 0.0, MAX_HEIGHT)  # as the env's arrays hold it
        self.samples.append((observation.color, height,
                             np.packbits(cup_labels(observation.instances, observation.height,
                                                    observation.grid))))
        return self.inner.act(observation, avoid, env)


_worker: dict[str, Any] = {}


def _init(seed: int, data: Path) -> None:
    recorder = Recorder(make_policy(RunSpec(model="oracle", seed=seed), threads=1))
    _worker.update(env=TotePickEnv(), recorder=recorder, rules=Rules(seed=seed), data=data)


def _collect(episode: int) -> int:
    recorder = _worker["recorder"]
    recorder.samples = []
    play_episode(_worker["env"], recorder, episode, _worker["rules"])
    color, height, labels = zip(*recorder.samples, strict=True)
    path = _worker["data"] / f"episode_{episode:05d}.npz"
    part = path.with_suffix(".part.npz")
    np.savez_compressed(part, color=np.stack(color), height=np.stack(height).astype(np.float16),
                        labels=np.stack(labels), tote_seed=episode_seed(_worker["rules"].seed,
                                                                        episode))
    os.replace(part, path)
    return len(color)


def collect(data: Path, episodes: int, seed: int, workers: int) -> None:
    """Stage 1: the rollouts not yet on disk."""
    data.mkdir(parents=True, exist_ok=True)
    missing = [e for e in range(episodes) if not (data / f"episode_{e:05d}.npz").exists()]
    with tqdm(total=episodes, initial=episodes - len(missing), unit="tote",
              desc="rollouts") as bar:
        for _ in ordered_map(_collect, missing, _init, (seed, data), workers):
            bar.update()


def load(data: Path, episodes: int, grid: TopDownGrid) -> dict[str, Any]:
    """Every step of the first `episodes` rollouts, in memory, labels unpacked on use."""
    color, height, labels, episode = [], [], [], []
    for e in range(episodes):
        try:
            with np.load(data / f"episode_{e:05d}.npz") as shard:
                color.append(shard["color"])
                height.append(shard["height"])
                labels.append(shard["labels"])
                episode += [e] * len(shard["color"])
        except (OSError, KeyError, ValueError) as error:
            raise UsageError(f"rollout {e} in {data} unreadable ({error}); delete it and "
                             "rerun to collect it again") from None
    return {"color": np.concatenate(color), "height": np.concatenate(height),
            "labels": np.concatenate(labels), "episode": np.array(episode),
            "plates": torch.from_numpy(plate_masks(grid))}


def batch(steps: dict[str, Any], index: np.ndarray, shape: tuple[int, ...]
          ) -> tuple[torch.Tensor, torch.Tensor]:
    images = torch.stack([image_tensor(steps["color"][i], steps["height"][i].astype(np.float32))
                          for i in index])
    count = int(np.prod(shape))
    labels = torch.from_numpy(np.stack([np.unpackbits(steps["labels"][i], count=count)
                                        .reshape(shape) for i in index])).float()
    return images, labels


def masked_bce(logits: torch.Tensor, labels: torch.Tensor, plates: torch.Tensor) -> torch.Tensor:
    """Mean cross-entropy over the cups of placements whose plate keeps off the walls."""
    weight = plates[None, :, None].expand_as(labels).float()
    loss = torch.nn.functional.binary_cross_entropy_with_logits(logits, labels, weight,
                                                                reduction="sum")
    return loss / weight.sum().clamp(min=1.0)


def regret(net: GraspQualityNet, steps: dict[str, Any], index: np.ndarray,
           shape: tuple[int, ...]) -> dict[str, float]:
    """Over held-out steps: the oracle's cups at the net's best placement, the most it
    could open anywhere, the cups the net would open there that the oracle would not (on
    another bag or off every bag: where double picks and leaks come from), and the
    cross-entropy."""
    plates = steps["plates"]
    chosen, best, off_label, losses = [], [], [], []
    net.eval()
    with torch.no_grad():
        for start in range(0, len(index), 4):
            images, labels = batch(steps, index[start:start + 4], shape)
            logits = net(images)
            losses.append(float(masked_bce(logits, labels, plates)) * len(images))
            probs = torch.sigmoid(logits)
            expected = torch.where(plates[None], probs.sum(2), -torch.inf)
            counts = torch.where(plates[None], labels.sum(2), 0.0)
            pick = expected.flatten(1).argmax(1)
            chosen += counts.flatten(1).gather(1, pick[:, None])[:, 0].tolist()
            best += counts.flatten(1).max(1).values.tolist()
            opened = (probs > 0.5) & (labels < 0.5)  # (B, yaws, cups, rows, cols)
            per_place = opened.sum(2).flatten(1).float()
            off_label += per_place.gather(1, pick[:, None])[:, 0].tolist()
    net.train()
    return {"val_bce": sum(losses) / len(index), "cups_at_choice": float(np.mean(chosen)),
            "cups_best": float(np.mean(best)),
            "choice_share": float(np.sum(chosen) / max(np.sum(best), 1.0)),
            "cups_opened_off_label": float(np.mean(off_label))}


def lr_share(step: int, iters: int) -> float:
    """The learning rate's share at a step: whole for the first DECAY_FROM of the steps, then
    falling linearly to nothing, so the last weights are not one noisy step's (batches of
    four move BatchNorm's statistics). A resumed run given more --iters is the longer run
    as long as it had not reached DECAY_FROM of its old steps."""
    start = DECAY_FROM * iters
    return 1.0 if step < start else max(iters - step, 0) / (iters - start)


def train(steps: dict[str, Any], out: Path, episodes: int, iters: int, batch_size: int,
          lr: float, seed: int, model: dict[str, int] | None = None) -> dict[str, Any]:
    """Stage 2, resumable from OUT/last.pt: the net (GraspQualityNet(**model)) and its
    validation history."""
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    net = GraspQualityNet(**(model or {}))
    optimiser = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    held_out = steps["episode"] >= episodes - max(1, int(round(episodes * VAL_SHARE)))
    train_index, val_index = np.flatnonzero(~held_out), np.flatnonzero(held_out)
    if len(train_index) == 0 or len(val_index) == 0:
        raise UsageError(f"{episodes} rollouts leave no training or validation steps")
    shape = (net.yaws, net.cups, *steps["plates"].shape[1:])
    state = {"step": 0, "wall_s": 0.0, "history": []}
    last = out / "last.pt"
    if last.exists():
        saved = torch.load(last, map_location="cpu", weights_only=False)
        net.load_state_dict(saved["model"])
        optimiser.load_state_dict(saved["optimiser"])
        state = saved["state"]
    start = time.perf_counter() - state["wall_s"]
    with tqdm(total=iters, initial=state["step"], unit="step", desc="train") as bar:
        while state["step"] < iters:
            rng = np.random.default_rng([seed, state["step"]])  # a batch per step: resumable
            images, labels = batch(steps, rng.choice(train_index, batch_size), shape)
            loss = masked_bce(net(images), labels, steps["plates"])
            for group in optimiser.param_groups:
                group["lr"] = lr * lr_share(state["step"], iters)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            state["step"] += 1
            bar.update()
            bar.set_postfix(loss=f"{loss.item():.4f}")
            if state["step"] % CHECKPOINT_EVERY == 0 or state["step"] == iters:
                state["history"].append({"step": state["step"], "train_bce": loss.item(),
                                         **regret(net, steps, val_index, shape)})
                state["wall_s"] = time.perf_counter() - start
                torch.save({"model": net.state_dict(), "optimiser": optimiser.state_dict(),
                            "state": state}, last.with_suffix(".part"))
                os.replace(last.with_suffix(".part"), last)
    return {"net": net, "state": state, "train_steps": len(train_index),
            "val_steps": len(val_index), "final": regret(net, steps, val_index, shape)}


def ship(trained: dict[str, Any], args: argparse.Namespace) -> None:
    """Stage 3: the weights (model and its constructor's settings only) and the card."""
    net = trained["net"]
    torch.save({"model": net.state_dict(),
                "config": {"yaws": net.yaws, "cups": net.cups, "width": net.width}}, SHIPPED)
    state = trained["state"]
    card = {"kind": "grasp_fcn", "file": repository_path(SHIPPED), "protocol": PROTOCOL_VERSION,
            "model_config": {"yaws": net.yaws, "cups": net.cups, "width": net.width},
            "data_set": {"source": "env rollouts of the planner on the oracle's masks",
                         "seed": args.seed, "episodes": args.episodes,
                         "train_steps": trained["train_steps"],
                         "val_steps": trained["val_steps"],
                         "scene_config": SceneConfig().__dict__},
            "iterations": state["step"], "batch": args.batch, "lr": args.lr,
            "train_wall_s": round(state["wall_s"], 1), "threads": args.threads,
            "metrics": trained["final"], "history": state["history"],
            **provenance(), "bytes": SHIPPED.stat().st_size}
    SHIPPED.with_suffix(".json").write_text(json.dumps(card, indent=2) + "\n")
    print(f"wrote {repository_path(SHIPPED)} and its card")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True, help="rollout folder (made if missing)")
    parser.add_argument("--out", required=True, help="training folder: OUT/last.pt resumes")
    parser.add_argument("--recipe", type=Path, default=RECIPE,
                        help="the schedule (default: the shipped grasp-fcn recipe)")
    parser.add_argument("--episodes", type=int, help="rollouts (default: the recipe's)")
    parser.add_argument("--iters", type=int, help="steps (default: the recipe's)")
    parser.add_argument("--batch", type=int, help="images a step (default: the recipe's)")
    parser.add_argument("--lr", type=float, help="peak rate (default: the recipe's)")
    parser.add_argument("--seed", type=int, help="rollout and batch seed (default: the "
                        "recipe's; the tables play seed 0)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--threads", type=int, help="torch threads (default: picksim.threads)")
    parser.add_argument("--ship", action="store_true",
                        help="write assets/weights/grasp_fcn.{pt,json} at the end")
    args = parser.parse_args()
    recipe = read_recipe(args.recipe)
    for key in ("episodes", "iters", "batch", "lr", "seed"):
        if getattr(args, key) is None:
            setattr(args, key, getattr(recipe, key))
    if min(args.episodes, args.iters, args.batch) < 1:
        raise UsageError("--episodes, --iters and --batch must be at least 1")
    collect(Path(args.data), args.episodes, args.seed, args.workers)
    args.threads = set_torch_threads(args.threads)
    steps = load(Path(args.data), args.episodes, TopDownGrid.from_config(SceneConfig()))
    trained = train(steps, Path(args.out), args.episodes, args.iters, args.batch, args.lr,
                    args.seed, recipe.model)
    print(json.dumps(trained["final"]))
    if args.ship:
        ship(trained, args)


if __name__ == "__main__":
    run_script(main, "train_grasp_policy.py")
