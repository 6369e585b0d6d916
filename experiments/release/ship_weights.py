"""Ship a trained model: fp16 weights in assets/weights/<kind>.pt plus its JSON model card.

    python experiments/release/ship_weights.py --train runs/train-latent --kind latent [--machine M]
        [--name latent_spatial]   # an ablation's file beside the shipped one
    python experiments/release/ship_weights.py --kind latent --eval runs/eval   # add the metrics

The card records the data set (its generate.json: scene config, seed, splits), the
iterations, training wall time (from train.jsonl), the init checkpoint, the machine, the
commit and the file size. The second form adds the rows of an evaluation of the shipped
file itself (`picksim eval` without --weights) to the card. Refuses files over 25 MB.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from picksim.bench.registry import WEIGHTS_DIR
from picksim.errors import UsageError, run_script
from picksim.provenance import provenance, repository_path
from segmentation.checkpoint import load, read, save
from segmentation.digest import weights_key

LIMIT_BYTES = 25 * 10**6


def training_seconds(log: Path, until: int | None = None) -> float:
    """Wall time of the training: the `seconds` of each resumed segment, added up; with
    `until`, of its steps up to that one."""
    total, last = 0.0, 0.0
    for line in log.read_text().splitlines():
        record = json.loads(line)
        if "seconds" not in record:
            continue
        if until is not None and record.get("step", 0) > until:
            break
        if record["seconds"] < last:  # a resumed run restarts its clock
            total += last
        last = record["seconds"]
    return total + last


def kept_start(train: Path, init: dict | None) -> tuple[Path, int] | None:
    """The earlier stage's folder and step the last stage started from, where its `init` is
    a kept step (`steps/model-N.pt`) of a stage of this training: that stage counts up to
    that step, not to where it went on to."""
    if not init or not init.get("checkpoint"):
        return None
    start = Path(init["checkpoint"]).resolve()
    for folder in train.resolve().glob("stage-*"):
        if start.parent == folder / "steps" and start.stem.startswith("model-"):
            return folder, int(start.stem.removeprefix("model-"))
    return None


def stage_times(train: Path, start: tuple[Path, int] | None = None
                ) -> list[dict[str, float | str]]:
    """Each stage of a recipe's training (the earlier ones in train/stage-NAME, the last in
    train itself): its name, steps and wall time, in the order they ran; the stage the last
    started from a kept step of (`start`, from `kept_start`) counts to that step."""
    folders = sorted(train.glob("stage-*/train.jsonl"), key=lambda f: f.stat().st_mtime)
    stages = []
    for log in [*folders, train / "train.jsonl"]:
        model = log.parent / "model.pt"
        meta = read(model)["meta"] if model.is_file() else {}
        until = start[1] if start and log.parent.resolve() == start[0] else None
        stages.append({"stage": (meta.get("recipe") or {}).get("stage", log.parent.name),
                       "iterations": until if until is not None else meta.get("iterations"),
                       "wall_s": round(training_seconds(log, until), 1)})
    return stages


def add_metrics(kind: str, name: str, folder: Path) -> None:
    """Put the evaluation rows of the shipped file (matched by its content hash) in its card."""
    weights = WEIGHTS_DIR / f"{name}.pt"
    card_path = weights.with_suffix(".json")
    card = json.loads(card_path.read_text())
    if not (folder / "metrics.json").is_file():
        raise UsageError(f"{folder} holds no metrics.json: give the --out of a picksim eval")
    metrics = json.loads((folder / "metrics.json").read_text())
    key = weights_key(weights)
    rows = {label: {k: v for k, v in row.items() if not k.endswith("_file")}
            for label, row in metrics["rows"].items() if key in row["model"]}
    if not rows:
        raise UsageError(f"{folder / 'metrics.json'} has no rows of {weights} ({key})")
    card.pop("metrics_missing", None)  # a card's note that it had no rows yet
    card["metrics"] = {"eval_folder": str(folder), "data": metrics["data"],
                       "split": metrics["split"], "rows": rows,
                       "timing": metrics["timing"].get(kind), **provenance()}
    card_path.write_text(json.dumps(card, indent=2) + "\n")
    print(f"added {', '.join(rows)} to {card_path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--train", help="training folder with model.pt")
    parser.add_argument("--kind", required=True, choices=["maskrcnn", "latent"])
    parser.add_argument("--eval", help="evaluation folder (picksim eval --out)")
    parser.add_argument("--machine", help="where it trained (default: this machine)")
    parser.add_argument("--note", help="what the card should say that the files do not")
    parser.add_argument("--name", help="file name in assets/weights, without .pt (default: KIND)")
    args = parser.parse_args()
    name = args.name or args.kind
    if args.eval:
        add_metrics(args.kind, name, Path(args.eval))
        return
    if not args.train:
        parser.error("--train or --eval is needed")
    train = Path(args.train)
    model, config, meta = load(train / "model.pt", args.kind)
    out = WEIGHTS_DIR / f"{name}.pt"
    out.parent.mkdir(parents=True, exist_ok=True)
    data = Path(meta["data"])
    generated = json.loads((data / "generate.json").read_text())
    log = [json.loads(line) for line in (train / "train.jsonl").read_text().splitlines()]
    last = [r for r in log if "loss" in r][-1]
    kept = kept_start(train, meta.get("init"))
    stages = stage_times(train, kept)
    card = {"kind": args.kind, "file": f"assets/weights/{name}.pt",
            "data_set": {"path": repository_path(data), "seed": generated["seed"],
                         "splits": generated["splits"], "scene_config": generated["scene_config"]},
            "iterations": meta["iterations"], "batch": meta["train_config"]["batch"],
            "train_config": meta["train_config"], "init": meta.get("init"),
            "recipe": meta.get("recipe"), "stages": stages,
            "train_wall_s": round(sum(s["wall_s"] for s in stages), 1),
            "final_loss": last["loss"],
            "latent_checks": [r for r in log if "val" in r][-3:],
            "model_config": json.loads(json.dumps(config.__dict__)),
            **({"model_form": config.form} if args.kind == "latent" else {}),
            **provenance()}
    if args.machine:
        card["machine"] = args.machine
    if args.note:
        card["note"] = args.note
    if card["init"]:  # what the starting checkpoint had been trained on
        started = read(card["init"]["checkpoint"])["meta"]
        data_of_init = started.get("data")
        card["init"].update(iterations=started.get("iterations"),
                            data=data_of_init and repository_path(data_of_init),
                            checkpoint=(f"{kept[0].name}/steps/model-{kept[1]}.pt of the training"
                                        if kept else repository_path(card["init"]["checkpoint"])))
    save(out, args.kind, config, model, {**meta, "card": f"{name}.json"}, half=True)
    size = out.stat().st_size
    if size > LIMIT_BYTES:
        out.unlink()
        sys.exit(f"ship_weights: {out.name} would be {size / 1e6:.1f} MB, over the 25 MB limit")
    card["bytes"] = size
    (out.parent / f"{name}.json").write_text(json.dumps(card, indent=2) + "\n")
    print(f"wrote {out} ({size / 1e6:.1f} MB) and {out.parent / (name + '.json')}")


if __name__ == "__main__":
    run_script(main, "ship_weights.py")
