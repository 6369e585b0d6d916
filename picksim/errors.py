"""The one error type that the command line turns into a one-line message and exit 2."""

from __future__ import annotations

import sys
from collections.abc import Callable


class UsageError(Exception):
    """Bad input from the user: a wrong argument, file or data set, never a bug."""


def run_script(main: Callable[[], int | None], script: str) -> None:
    """Run an experiment script's main as the command line runs a command: a UsageError
    from anywhere below becomes one line naming the script, and exit 2."""
    from picksim.provenance import commit

    commit()  # the code the run starts from, before a long run can outlast an edit
    try:
        sys.exit(main())
    except UsageError as exc:
        print(f"{script}: {exc}", file=sys.stderr)
        sys.exit(2)
