"""An install that is not a clone works: the wheel holds every package and every shipped
file, and the product run from it reads its files from the wheel, not from a source tree."""

import os
import shutil
import subprocess
import sys
import tomllib
from fnmatch import fnmatch
from pathlib import Path

import pytest

from picksim.cli import main
from picksim.provenance import ROOT
from picksim_assets import CELLS_DIR, TOTES_DIR, shipped_names, shipped_or_path, shipped_path


def setuptools_table() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def tracked(folder: str) -> list[str]:
    out = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    return out.split()


def test_every_package_of_the_tree_is_installed():
    listed = set(setuptools_table()["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for top in ("picksim", "segmentation")
             for p in (ROOT / top).rglob("__init__.py")}
    assert found <= listed, f"not in pyproject's packages: {sorted(found - listed)}"


def test_every_shipped_file_is_package_data():
    patterns = setuptools_table()["package-data"]["picksim_assets"]
    files = [Path(f).relative_to("assets").as_posix() for f in tracked("assets")]
    assert files, "no tracked files under assets/"
    left_out = [f for f in files if not f.endswith(".py")
                and not any(fnmatch(f, p) for p in patterns)]
    assert not left_out, f"shipped files the wheel would leave out: {left_out}"


def test_a_bare_name_is_a_shipped_file_and_a_path_is_the_users():
    assert shipped_or_path("shifted", TOTES_DIR) == TOTES_DIR / "shifted.json"
    assert shipped_or_path("no_leak", CELLS_DIR) == CELLS_DIR / "no_leak.json"
    assert shipped_or_path("shifted.json", TOTES_DIR) == Path("shifted.json")
    assert shipped_or_path("./shifted", TOTES_DIR) == Path("./shifted")
    assert shipped_or_path("no_such_tote", TOTES_DIR) == Path("no_such_tote")
    assert "shifted" in shipped_names(TOTES_DIR) and "creases" in shipped_names(CELLS_DIR)


def test_a_recipe_init_under_assets_names_the_installed_file():
    assert shipped_path("assets/weights/maskrcnn.pt") == TOTES_DIR.parent / "weights/maskrcnn.pt"
    assert shipped_path("runs/train/model.pt") == Path("runs/train/model.pt")
    assert shipped_path("assets") == Path("assets")


def test_regress_update_writes_only_a_baseline_the_user_names(capsys):
    assert main(["regress", "--update"]) == 2
    assert "--baseline" in capsys.readouterr().err


@pytest.mark.slow
def test_the_built_wheel_runs_the_oracle_and_the_main_job(tmp_path):
    # Built from a copy of the tracked files: setuptools leaves build/ in the folder it
    # builds, whose stale copies of moved or deleted modules would enter the next wheel.
    source = tmp_path / "source"
    for name in (n for n in tracked(".") if (ROOT / n).is_file()):
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, source / name)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                    str(source)], check=True, capture_output=True)
    target = tmp_path / "site"
    wheel = next(wheels.glob("picksim-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), str(wheel)], check=True, capture_output=True)
    # A user's folder, far from the source tree; the installed copy comes first on the path.
    work = tmp_path / "user"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": str(target), "OMP_NUM_THREADS": "1"}

    def picksim(*args: str) -> subprocess.CompletedProcess:
        code = "import sys; from picksim.cli import main; sys.exit(main(sys.argv[1:]))"
        return subprocess.run([sys.executable, "-c", code, *args], cwd=work, env=env,
                              capture_output=True, text=True)

    where = subprocess.run([sys.executable, "-c", "import picksim, picksim_assets; "
                            "print(picksim.__file__); print(picksim_assets.ARM_URDF)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True)
    assert all(line.startswith(str(target)) for line in where.stdout.split()), where.stdout
    for model, *options in (["oracle"], ["latent", "--p", "0.9"]):
        done = picksim("run", "--model", model, *options, "--grasps", "3", "--workers", "1",
                       "--out", model)
        assert done.returncode == 0, done.stderr[-2000:]
        assert (work / model / "records.jsonl").read_text().count("\n") >= 3
    tote = picksim("scene", "--seed", "0", "--config", "shifted", "--out", "shifted.png")
    assert tote.returncode == 0, tote.stderr[-2000:]
