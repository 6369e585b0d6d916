"""Options a user controls: threads, flags that apply, defaults in --help, output folders."""

from __future__ import annotations

import pytest

from picksim.cli import _first_missing, _remove_if_empty, build_parser, main
from picksim.errors import UsageError
from picksim.threads import torch_threads


def test_threads_come_from_the_flag_then_the_environment_then_one(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert torch_threads() == 1
    assert torch_threads(3) == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "4")
    assert torch_threads() == 4 and torch_threads(2) == 2
    monkeypatch.setenv("OMP_NUM_THREADS", "many")
    with pytest.raises(UsageError, match="OMP_NUM_THREADS must be a whole number"):
        torch_threads()
    with pytest.raises(UsageError, match="--threads must be at least 1"):
        torch_threads(0)


def test_a_run_worker_uses_the_threads_given(monkeypatch, tmp_path):
    """The in-process worker sets torch's threads from --threads, not the core count."""
    import torch

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    before = torch.get_num_threads()
    try:
        for threads, expected in ((None, 1), ("2", 2)):
            argv = ["run", "--model", "oracle", "--grasps", "1", "--workers", "1",
                    "--config", "tests/tiny_tote.json", "--out", str(tmp_path / str(threads))]
            assert main(argv + (["--threads", threads] if threads else [])) == 0
            assert torch.get_num_threads() == expected
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize(("argv", "message"), [
    (["--model", "oracle", "--p", "0.8"], "--p does not apply to --model oracle"),
    (["--model", "maskrcnn", "--samples", "8"], "--samples does not apply to --model maskrcnn"),
    (["--model", "oracle-merge", "--px", "3"], "--px does not apply to --model oracle-merge"),
    (["--model", "oracle-bleed", "--merge", "0.5"], "--merge does not apply"),
    (["--model", "maskrcnn", "--mode", "union"], "--mode does not apply to --model maskrcnn"),
    (["--model", "oracle", "--weights", "x.pt"], "--weights does not apply to --model oracle"),
    (["--model", "latent", "--mode", "union", "--p", "0.8"], "--p does not apply to --mode union"),
    (["--model", "latent", "--mode", "mean", "--samples", "4"],
     "--samples does not apply to --mode mean"),
])
def test_an_option_the_model_does_not_read_is_refused(argv, message, tmp_path, capsys):
    assert main(["run", *argv, "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run").exists()


def test_every_option_of_every_command_says_its_default():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name, sub in commands.items():
        for action in sub._actions:
            if not action.option_strings or action.dest == "help" or action.required:
                continue
            text = sub._get_formatter()._expand_help(action) if action.help else ""
            has = "default" in text or action.default is False  # a flag's default is off
            assert has, f"picksim {name} {action.option_strings[0]}: {text!r}"


def test_compare_with_one_run_prints_no_comparison_legend(tmp_path, capsys):
    folder = tmp_path / "run"
    assert main(["run", "--model", "oracle", "--grasps", "1", "--workers", "1",
                 "--config", "tests/tiny_tote.json", "--out", str(folder)]) == 0
    capsys.readouterr()
    assert main(["compare", str(folder)]) == 0
    assert "differs from the first run" not in capsys.readouterr().out
    assert main(["compare", str(folder), str(folder)]) == 0
    assert "differs from the first run" in capsys.readouterr().out


def test_only_the_empty_folders_a_command_made_are_removed(tmp_path):
    out = tmp_path / "a" / "b" / "c"
    assert _first_missing(out) == tmp_path / "a"
    out.mkdir(parents=True)
    _remove_if_empty(tmp_path / "a")
    assert not (tmp_path / "a").exists() and tmp_path.exists()
    out.mkdir(parents=True)
    (out / "kept.txt").write_text("x")
    _remove_if_empty(tmp_path / "a")
    assert (out / "kept.txt").read_text() == "x"
    assert _first_missing(tmp_path) is None


def test_a_failed_eval_leaves_no_empty_folder(tmp_path, capsys):
    out = tmp_path / "new" / "eval"
    assert main(["eval", "--data", str(tmp_path / "nothing"), "--model", "oracle",
                 "--out", str(out)]) == 2
    assert not (tmp_path / "new").exists()
