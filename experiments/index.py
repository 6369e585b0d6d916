"""experiments/README.md, the index of the lab: per script, the question it answers, how to
run it, and the result files it wrote, each marked current (this protocol) or history.
The lab has three rooms: the benchmark's standing tools (experiments/*.py), the speed and
memory benchmarks (experiments/bench/) and the release tools (experiments/release/); an
investigation whose question is answered leaves the tree (docs/HISTORY.md names the
commit that held it) and its result files stay.

    python experiments/index.py

The question is the first paragraph of the script's docstring; a result file belongs to
the script its recorded command ran (`command` in its JSON; a Markdown or picture file
goes with the JSON of its name). tests/test_experiments_index.py checks that the file is
what this script writes and that it names every file in experiments/results.
"""

from __future__ import annotations

import ast
import json
import re
from pathlib import Path

from figures import result_protocol  # experiments/ is on the path: sys.path[0], or pytest's

from picksim.errors import run_script
from picksim.protocol import PROTOCOL_VERSION
from picksim.provenance import RESULTS, ROOT

EXPERIMENTS = ROOT / "experiments"
INDEX = EXPERIMENTS / "README.md"
OTHER = ("(no script in the tree: written by hand, by a command of the CLI, or by an "
         "investigation that left the tree, docs/HISTORY.md \"Investigations that left the "
         "tree\")")
# (folder under experiments/, heading): the rooms, standing tools first.
ROOMS = (("", "The benchmark's standing tools"), ("bench", "Speed and memory benchmarks"),
         ("release", "Release tools: shipping weights, training the grasp policy"))


def question(script: Path) -> str:
    doc = ast.get_docstring(ast.parse(script.read_text())) or ""
    return " ".join(doc.split("\n\n")[0].split())


def usage(script: Path) -> str:
    """The docstring's indented usage line(s), or `python experiments/NAME.py`."""
    doc = ast.get_docstring(ast.parse(script.read_text())) or ""
    lines = [line.strip() for line in doc.splitlines() if line.startswith("    python ")
             or (line.startswith("        ") and line.strip().startswith("["))]
    return " ".join(lines) if lines else f"python {script.relative_to(ROOT).as_posix()}"


HISTORY = RESULTS / "history"  # result files of older protocols


def result_files() -> list[Path]:
    """Every result file: the current ones, then the history folder's."""
    return [p for folder in (RESULTS, HISTORY) for p in sorted(folder.iterdir())
            if p.is_file() and p.name != "README.md"]


def result_owner(path: Path, scripts: set[str]) -> tuple[str, str | None]:
    """(script name, protocol) of a result file: from the command and protocol of the JSON
    of its name (a Markdown or picture file goes with it; a picture named NAME_FIGURE.png,
    as eval_models.py copies its plots, goes with NAME.json)."""
    parts = path.name.split(".")[0].split("_")
    candidates = [path.parent / f"{'_'.join(parts[:n])}.json" for n in range(len(parts), 0, -1)]
    path = next((p for p in candidates if p.is_file()), candidates[0])
    doc: dict = {}
    if path.is_file():
        try:
            loaded = json.loads(path.read_text())
            doc = loaded if isinstance(loaded, dict) else {}
        except (json.JSONDecodeError, UnicodeDecodeError):
            doc = {}
    found = re.search(r"experiments/(?:[a-z]+/)?([a-z_0-9]+)\.py", str(doc.get("command", "")))
    owner = found[1] if found and found[1] in scripts else OTHER
    return owner, protocol_of(doc)


def protocol_of(doc: dict) -> str | None:
    try:
        return result_protocol(doc)
    except ValueError:
        return "several"


def scripts_of(room: str) -> list[Path]:
    return sorted((EXPERIMENTS / room).glob("*.py"))


def names_of_scripts() -> set[str]:
    return {p.stem for room, _ in ROOMS for p in scripts_of(room)}


def index_text() -> str:
    names = names_of_scripts()
    files: dict[str, list[tuple[str, str | None]]] = {}
    for path in result_files():
        owner, protocol = result_owner(path, names)
        files.setdefault(owner, []).append((path.relative_to(RESULTS).as_posix(), protocol))
    lines = ["# The lab: experiments and their results", "",
             "Made by `python experiments/index.py` (a test checks it is current). Each "
             "script answers one question; run it from the repository's root. A result "
             f"file is **current** when made under protocol {PROTOCOL_VERSION}; files of "
             "older protocols are history and live in `results/history/` (their protocol "
             "named; what changed is in docs/HISTORY.md). The "
             "figures the documents quote are made by `python experiments/figures.py`; the "
             "narrative of the results is experiments/results/README.md. Lab-only code the "
             "scripts share is in `experiments/lab/`.", ""]
    for room, heading in ROOMS:
        lines += [f"## {heading}", ""]
        for script in scripts_of(room):
            lines += [f"### {script.relative_to(EXPERIMENTS).as_posix()}", "", question(script),
                      "", f"`{usage(script)}`", ""]
            lines += _file_lines(files.get(script.stem, []))
    if OTHER in files:
        lines += ["## Other result files", "", OTHER, ""] + _file_lines(files[OTHER])
    return "\n".join(lines).rstrip("\n") + "\n"


def _file_lines(entries: list[tuple[str, str | None]]) -> list[str]:
    if not entries:
        return ["Writes no result file.", ""]
    out = []
    for name, protocol in entries:
        state = ("current" if protocol == PROTOCOL_VERSION
                 else f"history, protocol {protocol}" if protocol else "history, protocol unknown")
        out.append(f"- `results/{name}` ({state})")
    return out + [""]


def main() -> int:
    INDEX.write_text(index_text())
    print(f"wrote {INDEX.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    run_script(main, "index.py")
