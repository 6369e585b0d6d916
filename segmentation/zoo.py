"""The model zoo: one file per trained model, `assets/recipes/NAME.json`, as detectron2's
model zoo keeps one config per model. The file names the model once, and holds all that
is known of it: its architecture (`model`), how it is trained (`init`, `stages`), and, for
a shipped model, its weights file (a JSON card beside it in assets/weights), the one-line
summary the command line shows, the form of its model (latent models: the config class
its fields belong to, which its checkpoints store), the
rule its samples are merged by, and whether `picksim eval` has rows for it.

The registry of runnable models, `picksim eval`'s resolution and the tests' table of
shipped models read it from here. The learned grasp policy has its file here too (kind
`grasp_fcn`, trained by experiments/release/train_grasp_policy.py, which reads it): a
model of the benchmark, though not a segmenter, so `segmentation.recipes` leaves it out.
Reading the zoo is JSON alone (no torch), so the command line can list the names before
anything heavy is loaded; `recipes.parse_recipe` checks the same files in full.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass

from picksim_assets import RECIPES_DIR

# The zoo's own keys of a recipe file, beside the recipe's.
ZOO_KEYS = ("weights", "summary", "form", "sample_rule", "evaluates")
SAMPLE_RULES = ("reference", "text")  # segmentation.inference: REFERENCE_RULE, TEXT_RULE


@dataclass(frozen=True)
class ZooEntry:
    """A shipped model: its name, what it is and where its weights lie."""

    name: str
    kind: str  # "maskrcnn" or "latent", or "grasp_fcn" (picksim's learned grasp policy)
    summary: str
    weights: str  # a file in assets/weights; its card is the .json of the same stem
    form: str | None = None  # latent: its checkpoints' form (segmentation.latent_build)
    sample_rule: str | None = None  # latent: one of SAMPLE_RULES
    evaluates: bool = False  # `picksim eval` has rows (Tables II and III) for it


def check_zoo_fields(doc: dict, where: str) -> None:
    """A ValueError naming the first bad zoo key of a recipe document: a shipped model
    needs a summary, and a latent one its form and sample rule."""
    if doc.get("weights") is None:
        extra = [k for k in ZOO_KEYS if k in doc and k not in ("weights", "form")]
        if extra:
            raise ValueError(f"recipe {where}: {', '.join(extra)} describe shipped weights; "
                             "name the weights file too")
        return
    if not isinstance(doc["weights"], str) or not doc["weights"].endswith(".pt"):
        raise ValueError(f"recipe {where}: weights must name a .pt file in assets/weights")
    if not isinstance(doc.get("summary"), str) or not doc["summary"]:
        raise ValueError(f"recipe {where}: a shipped model needs a summary (one line)")
    if not isinstance(doc.get("evaluates", False), bool):
        raise ValueError(f"recipe {where}: evaluates must be true or false")
    if doc.get("kind") == "latent":
        if not isinstance(doc.get("form"), str):
            raise ValueError(f"recipe {where}: a latent model needs the form of its checkpoints")
        if doc.get("sample_rule") not in SAMPLE_RULES:
            raise ValueError(f"recipe {where}: sample_rule must be one of "
                             f"{', '.join(SAMPLE_RULES)}")
    elif "form" in doc or "sample_rule" in doc:
        raise ValueError(f"recipe {where}: form and sample_rule are a latent model's")


@functools.cache
def zoo() -> dict[str, ZooEntry]:
    """Every shipped model of the zoo, by name, in the order of the file names."""
    entries = {}
    for path in sorted(RECIPES_DIR.glob("*.json")):
        doc = json.loads(path.read_text())
        check_zoo_fields(doc, path.name)
        if doc.get("weights") is not None:
            entries[doc["name"]] = ZooEntry(doc["name"], doc["kind"], doc["summary"],
                                            doc["weights"], doc.get("form"),
                                            doc.get("sample_rule"), doc.get("evaluates", False))
    return entries
