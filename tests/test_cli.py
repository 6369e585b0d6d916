import subprocess
import sys

import pytest


def picksim(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "picksim.cli", *args], capture_output=True,
                          text=True, cwd=cwd)


@pytest.mark.parametrize("args, words", [
    (["scene", "--seed", "-1"], "--seed must be non-negative"),
    (["scene", "--out", "/no/such/folder/x.png"], "folder /no/such/folder does not exist"),
    (["scene", "--config", "/no/such.json"], "cannot read scene config"),
    (["generate", "--scenes", "0", "--out", "OUT"], "--scenes must be positive"),
    (["generate", "--scenes", "4", "--split", "train=1", "--out", "OUT"], "add up to 1"),
    (["generate", "--scenes", "4", "--workers", "0", "--out", "OUT"], "--workers must be"),
    (["generate", "--scenes", "2", "--out", "FILE/sub"], "cannot create data set folder"),
    (["generate", "--out", "OUT"], "the following arguments are required: --scenes"),
    (["fly"], "invalid choice"),
    (["run", "--model", "oracle-merge", "--merge", "1.5"], "--merge must lie in [0, 1]"),
    (["run", "--model", "oracle-bleed", "--px", "0"], "--px must be at least 1"),
    (["run", "--model", "mystery"], "unknown model 'mystery'"),
    (["run", "--model", "oracle", "--mode", "union"], "--mode does not apply to --model oracle"),
    (["sensitivity", "--merge", "0,-0.1"], "--merge values must lie in [0, 1]"),
    (["sensitivity", "--px", "2,0"], "--px values must be at least 1"),
    (["sensitivity", "--px", "two"], "--px needs comma-separated numbers"),
    (["train", "--model", "latent", "--data", "OUT", "--lr", "-1"], "lr must be positive"),
    (["train", "--model", "no-such-model", "--data", "OUT"], "invalid choice"),
    (["train", "--recipe", "FILE", "--data", "OUT"], "is not a JSON file"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, words):
    (tmp_path / "FILE").write_text("x")
    args = [a.replace("OUT", str(tmp_path / "out")).replace("FILE", str(tmp_path / "FILE"))
            for a in args]
    result = picksim(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("picksim: error:")
    assert words in lines[0]


def test_corrupt_config_is_one_line(tmp_path):
    config = tmp_path / "c.json"
    config.write_text('{"rim_contrast": 3}')
    result = picksim("scene", "--config", str(config), "--out", str(tmp_path / "s.png"))
    assert result.returncode == 2 and "rim_contrast must lie in [0, 1]" in result.stderr
    assert not (tmp_path / "s.png").exists()


@pytest.mark.slow
def test_scene_picture(tmp_path):
    out = tmp_path / "scene.png"
    result = picksim("scene", "--seed", "3", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in result.stdout
