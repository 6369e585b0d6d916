"""The product's own files, installed as the package `picksim_assets` (pyproject maps it to
this folder): the arm, the totes and cells, the recipes, the shipped weights and the CI
baseline. Every module that reads one of them takes its path from here, so that a clone
and an installed wheel read the same files, and nothing looks beside the source tree.

A file is named by the user either as a path or, for the shipped ones, by its name alone
(`--config shifted` is `totes/shifted.json` here)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent
ARM_URDF = ROOT / "irb1300_suction.urdf"
WEIGHTS_DIR = ROOT / "weights"
RECIPES_DIR = ROOT / "recipes"
TOTES_DIR = ROOT / "totes"
CELLS_DIR = ROOT / "cells"
BASELINE = ROOT / "baselines" / "dpr.json"


def shipped_names(folder: Path) -> list[str]:
    """The names of the shipped JSON files in one of the folders above."""
    return sorted(p.stem for p in folder.glob("*.json"))


def shipped_or_path(text: str, folder: Path) -> Path:
    """`text` as a file: the shipped `folder/TEXT.json` when `text` is a bare name of one
    (no folder, no suffix), else the path as given. A path wins over a shipped name only
    by being written as a path, so `shifted` and `./shifted.json` never mix."""
    path = Path(text)
    if path.name == text and not path.suffix and (folder / f"{text}.json").is_file():
        return folder / f"{text}.json"
    return path


def shipped_path(text: str) -> Path:
    """A recipe's `init`: a path beginning `assets/` names a shipped file (so a recipe reads
    the same in a clone and in an installed wheel); any other path is the user's."""
    parts = Path(text).parts
    if len(parts) > 1 and parts[0] == "assets":
        return ROOT.joinpath(*parts[1:])
    return Path(text)
