"""The repository stands alone: no document or code points outside it."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def tracked_text_files() -> list[Path]:
    names = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    return [ROOT / n for n in names if Path(n).suffix in {".md", ".py", ".json", ".toml", ""}
            and (ROOT / n).is_file()]


def test_no_file_points_outside_the_repository():
    outside = "../" + "shared"  # spelled apart so that this file does not match itself
    hits = [str(p.relative_to(ROOT)) for p in tracked_text_files()
            if outside in p.read_text(errors="ignore")]
    assert hits == []


def test_the_paper_is_described_in_the_repository():
    text = (ROOT / "docs" / "PAPER.md").read_text()
    assert "Latent-MaskRCNN" in text and "ICRA" in text and "https://" in text
    assert "docs/PAPER.md" in (ROOT / "README.md").read_text()
