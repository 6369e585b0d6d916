"""Every file and folder a user hands the CLI, made bad every way we could think of (and
random bytes): one line naming the input, exit 2, nothing written, the input untouched."""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from picksim.cli import main

# Bad contents for a file: empty, text of every kind a first character steers the unpickler
# by, JSON of the wrong shape, a zip that is no torch file, a pickle of the wrong thing.
BAD_BYTES = {
    "empty": b"",
    "text": b"hello world\n",
    "digit text": b"12 monkeys\n",
    "bracket text": b"[not json",
    "json list": b"[1, 2, 3]",
    "json null": b"null",
    "json object": b'{"bags_min": "many"}',
    "unknown key": b'{"no_such_knob": 1}',
    "binary": bytes(range(256)),
    "pickle of a list": pickle.dumps([1, 2, 3]),
}


def zip_bytes(tmp: Path) -> bytes:
    path = tmp / "z.zip"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data.pkl", b"\x80\x04K\x01.")
    return path.read_bytes()


def bad_file(tmp: Path, kind: str, name: str) -> Path:
    """A file (or a folder, or nothing) where the CLI wants a file."""
    path = tmp / name
    if kind == "missing":
        return path
    if kind == "folder":
        path.mkdir()
        return path
    path.write_bytes(zip_bytes(tmp) if kind == "zip" else BAD_BYTES[kind])
    return path


FILE_KINDS = [*BAD_BYTES, "zip", "missing", "folder"]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else b"<dir>"
            for p in sorted(folder.rglob("*"))}


def check_refused(argv: list[str], tmp: Path, capsys, *names: str) -> None:
    """main(argv): exit 2, one line on stderr naming one of `names`, nothing under tmp
    changed (no output made, the input's bytes as they were)."""
    before = snapshot(tmp)
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, (argv, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("picksim: error: "), err
    assert any(name in lines[0] for name in names), (names, err)
    assert snapshot(tmp) == before, argv


# Commands that read one user file, with where that file goes; OUT is a folder (or file)
# that must not appear.
FILE_COMMANDS = {
    "weights (maskrcnn)": (["run", "--model", "maskrcnn", "--weights", "{f}", "--grasps", "1",
                            "--out", "{o}"], "w.pt"),
    "weights (latent)": (["run", "--model", "latent", "--weights", "{f}", "--grasps", "1",
                          "--out", "{o}"], "w.pt"),
    "weights (grasp-fcn)": (["run", "--model", "grasp-fcn", "--weights", "{f}", "--grasps", "1",
                             "--workers", "1", "--out", "{o}"], "w.pt"),
    "init checkpoint": (["train", "--model", "maskrcnn", "--data", "{d}", "--init", "{f}",
                         "--iters", "1", "--out", "{o}"], "init.pt"),
    "eval weights": (["eval", "--data", "{d}", "--model", "maskrcnn", "--weights", "{f}",
                      "--out", "{o}"], "w.pt"),
    "scene config (scene)": (["scene", "--config", "{f}", "--out", "{o}.png"], "tote.json"),
    "scene config (run)": (["run", "--model", "oracle", "--config", "{f}", "--grasps", "1",
                            "--out", "{o}"], "tote.json"),
    "scene config (generate)": (["generate", "--scenes", "1", "--config", "{f}", "--out",
                                 "{o}"], "tote.json"),
    "scene config (sensitivity)": (["sensitivity", "--grasps", "1", "--config", "{f}",
                                    "--out", "{o}"], "tote.json"),
    "baseline": (["regress", "--baseline", "{f}", "--out", "{o}"], "dpr.json"),
    "cell config (run)": (["run", "--model", "oracle", "--cell", "{f}", "--grasps", "1",
                           "--out", "{o}"], "cell.json"),
    "cell config (sensitivity)": (["sensitivity", "--grasps", "1", "--cell", "{f}",
                                   "--out", "{o}"], "cell.json"),
    "cell config (regress)": (["regress", "--update", "--baseline", "{o}.json", "--cell",
                               "{f}", "--out", "{o}"], "cell.json"),
}
# Where the command accepts some of the bad contents as valid (an empty JSON object is no
# override at all, so no such case is listed): none of those above do.


@pytest.fixture()
def good_data(tmp_path_factory) -> Path:
    """A data-set folder that is itself wrong (no annotations), for the commands whose
    other input is under test: they must name the first bad input they read."""
    return tmp_path_factory.mktemp("data")


@pytest.mark.parametrize("kind", FILE_KINDS)
@pytest.mark.parametrize("command", list(FILE_COMMANDS))
def test_a_bad_file_is_one_line_and_exit_2(command, kind, tmp_path, capsys, good_data):
    template, name = FILE_COMMANDS[command]
    work = tmp_path / "work"
    work.mkdir()
    path = bad_file(work, kind, name)
    out = work / "out"
    argv = [a.format(f=path, o=out, d=good_data) for a in template]
    before = snapshot(good_data)
    # The line names the file under test, or (where it is read after it) the data set.
    check_refused(argv, tmp_path, capsys, str(path), str(good_data))
    assert snapshot(good_data) == before


@pytest.mark.parametrize("content, words", [
    ('{"leaks": {"film_crease_density": -1}}', "film_crease_density"),
    ('{"leaks": {"edge_leak_length": 0.2}}', "edge_leak_length"),
    ('{"leaks": {"edge_leak_length": "wide"}}', "edge_leak_length"),
    ('{"leak": {}}', "leak"),
    ('{"leaks": 3}', "leaks"),
    ('{"cup_force": -25}', "cup_force"),
    ('{"seal": {"rim_spread": null}}', "rim_spread"),
])
def test_a_bad_cell_value_is_one_line_naming_it(content, words, tmp_path, capsys):
    path = tmp_path / "cell.json"
    path.write_text(content)
    check_refused(["run", "--model", "oracle", "--cell", str(path), "--grasps", "1", "--out",
                   str(tmp_path / "out")], tmp_path, capsys, words)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=300))
def test_random_bytes_as_weights_are_one_error(data, tmp_path, capsys):
    path = tmp_path / "random.pt"
    path.write_bytes(data)
    # One worker, in this process: the weights' check is the same in a worker process
    # (test_harness), which would spawn two per example.
    code = main(["run", "--model", "maskrcnn", "--weights", str(path), "--grasps", "1",
                 "--workers", "1", "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and str(path) in err
    assert not (tmp_path / "never").exists()


def test_a_foreign_pickle_header_is_one_line_without_torchs_warning(tmp_path):
    """Pickle protocol 204 makes torch warn before it fails; pytest keeps warnings out of
    capsys, so the command runs as a user's would."""
    path = tmp_path / "p204.pt"
    path.write_bytes(b"\x80\xcc\x01\x02\x03junkjunkjunk")
    done = subprocess.run([sys.executable, "-m", "picksim.cli", "run", "--model", "maskrcnn",
                           "--weights", str(path), "--grasps", "1", "--workers", "1",
                           "--out", str(tmp_path / "never")], capture_output=True, text=True)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "corrupt or not a torch file" in done.stderr


def folder_to_fill(root: Path, kind: str) -> bool:
    """The kinds every folder input shares: missing, a file in its place, an empty folder
    (made here); True where the caller is to fill the folder in."""
    if kind == "missing":
        return False
    if kind == "a file":
        root.write_text("not a folder")
        return False
    root.mkdir()
    return kind != "empty folder"


def data_folder(tmp: Path, kind: str) -> Path:
    """A data set gone wrong: missing, a file, empty, annotations that are not a data set."""
    root = tmp / "data"
    if not folder_to_fill(root, kind):
        return root
    (root / "annotations").mkdir()
    text = {"corrupt json": "{", "wrong shape": "[1]", "no images": json.dumps(
        {"info": {"height_scale_m": 0.001, "pixel_size_m": 0.0025}, "images": [],
         "annotations": []}),
        "missing keys": json.dumps({"images": []})}[kind]
    for split in ("train", "val"):
        (root / "annotations" / f"{split}.json").write_text(text)
    return root


DATA_KINDS = ["missing", "a file", "empty folder", "corrupt json", "wrong shape", "no images",
              "missing keys"]


@pytest.mark.parametrize("kind", DATA_KINDS)
@pytest.mark.parametrize("command", ["train", "eval"])
def test_a_bad_data_set_is_one_line_and_exit_2(command, kind, tmp_path, capsys):
    root = data_folder(tmp_path, kind)
    out = tmp_path / "out"
    argv = (["train", "--model", "maskrcnn", "--data", str(root), "--iters", "1"]
            if command == "train" else ["eval", "--data", str(root), "--model", "oracle"])
    check_refused([*argv, "--out", str(out)], tmp_path, capsys, str(root))


def run_folder(tmp: Path, kind: str) -> Path:
    """A run folder gone wrong."""
    root = tmp / "run"
    if not folder_to_fill(root, kind):
        return root
    if kind == "corrupt summary":
        (root / "summary.json").write_text("{")
        (root / "records.jsonl").write_text("")
    elif kind == "summary of a list":
        (root / "summary.json").write_text("[]")
    elif kind == "records only":
        (root / "records.jsonl").write_text('{"episode": 0}\n')
    elif kind == "corrupt run.json":
        (root / "run.json").write_text("{")
        (root / "records.jsonl").write_text('{"episode": 0, "final": true}\n')
    return root


RUN_KINDS = ["missing", "a file", "empty folder", "corrupt summary", "summary of a list",
             "records only", "corrupt run.json"]


@pytest.mark.parametrize("kind", RUN_KINDS)
@pytest.mark.parametrize("command", ["compare", "report", "replay"])
def test_a_bad_run_folder_is_one_line_and_exit_2(command, kind, tmp_path, capsys):
    root = run_folder(tmp_path, kind)
    out = tmp_path / "out"
    argv = {"compare": ["compare", str(root), str(root)],
            "report": ["report", str(root), "--out", f"{out}.html"],
            "replay": ["replay", str(root), "--attempt", "0", "--out", f"{out}.png"]}[command]
    check_refused(argv, tmp_path, capsys, str(root))


# Output paths: a folder where a file goes, a file name without its ending, a missing
# parent, a place nobody can write; a file where a folder goes.
FILE_OUTPUTS = {"scene": (["scene", "--out"], ".png"),
                "report": (["report", "RUN", "--out"], ".html"),
                "replay": (["replay", "RUN", "--attempt", "0", "--out"], ".png")}


@pytest.fixture(scope="module")
def a_run(tmp_path_factory) -> Path:
    """A real, tiny oracle run for the commands that read one before they write."""
    folder = tmp_path_factory.mktemp("runs") / "oracle"
    assert main(["run", "--model", "oracle", "--grasps", "1", "--workers", "1",
                 "--config", str(Path(__file__).parent / "tiny_tote.json"),
                 "--out", str(folder)]) == 0
    return folder


@pytest.fixture()
def quiet_run(a_run, capsys) -> Path:
    capsys.readouterr()  # the fixture's own progress bar is not the command's output
    return a_run


@pytest.mark.parametrize("where", ["a folder", "a folder with slash", "no ending",
                                   "missing parent", "unwritable"])
@pytest.mark.parametrize("command", list(FILE_OUTPUTS))
def test_a_bad_output_file_is_one_line_and_exit_2(command, where, tmp_path, capsys,
                                                   quiet_run):
    prefix, suffix = FILE_OUTPUTS[command]
    target = {"a folder": str(tmp_path), "a folder with slash": f"{tmp_path}/",
              "no ending": str(tmp_path / "picture"),
              "missing parent": str(tmp_path / "no" / "such" / f"x{suffix}"),
              "unwritable": f"/proc/x{suffix}"}[where]
    argv = [str(quiet_run) if a == "RUN" else a for a in prefix] + [target]
    named = target.rstrip("/") if where != "missing parent" else str(tmp_path / "no")
    check_refused(argv, tmp_path, capsys, named)
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("command", ["run", "eval", "train", "generate", "sensitivity",
                                     "regress"])
def test_a_file_or_an_unwritable_place_as_output_folder(command, tmp_path, capsys):
    argv = {"run": ["run", "--model", "oracle", "--grasps", "1"],
            "eval": ["eval", "--data", str(tmp_path), "--model", "oracle"],
            "train": ["train", "--model", "maskrcnn", "--data", str(tmp_path)],
            "generate": ["generate", "--scenes", "1"],
            "sensitivity": ["sensitivity", "--grasps", "1"],
            "regress": ["regress"]}[command]
    blocker = tmp_path / "a_file"
    blocker.write_text("keep me")
    for out in (blocker, blocker / "below", Path("/proc/picksim-out")):
        code = main([*argv, "--out", str(out)])
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1, (out, err)
    assert blocker.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
