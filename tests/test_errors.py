"""An experiment script's bad input ends as the command line's does: one line, exit 2."""

import pytest

from picksim.errors import UsageError, run_script


def test_a_usage_error_becomes_one_line_naming_the_script_and_exit_2(capsys):
    def main() -> None:
        raise UsageError("runs/robot is not a run folder")

    with pytest.raises(SystemExit) as exit_:
        run_script(main, "robot_table")
    assert exit_.value.code == 2
    assert capsys.readouterr().err == "robot_table: runs/robot is not a run folder\n"


@pytest.mark.parametrize(("returned", "code"), [(None, None), (0, 0), (3, 3)])
def test_main_returns_its_exit_code(returned, code):
    with pytest.raises(SystemExit) as exit_:
        run_script(lambda: returned, "probe")
    assert exit_.value.code == code


def test_a_bug_is_not_hidden_as_a_usage_error():
    def main() -> None:
        raise KeyError("a bug")

    with pytest.raises(KeyError):
        run_script(main, "probe")
