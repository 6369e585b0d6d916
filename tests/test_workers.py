import functools
import itertools
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from concurrent.futures.process import _ExecutorManagerThread

import pytest
from slow_task import expected, wait_for_a_later_task

from picksim.workers import ordered_map

# A run whose parent is killed outright: its two workers sleep through endless tasks.
DRIVER = textwrap.dedent("""
    import itertools, time
    from picksim.workers import ordered_map

    def nap(task):
        time.sleep(0.5)
        return task

    if __name__ == "__main__":
        for _ in ordered_map(nap, itertools.count(), print, (), workers=2):
            pass
""")


def children(pid: int) -> list[int]:
    found = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    return [int(p) for p in found.split()]


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal: Linux")
def test_workers_end_when_their_run_is_killed(tmp_path):
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    workers: list[int] = []
    while len(workers) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
        # the pool's resource tracker is a child too; the workers run spawn_main
        workers = [p for p in children(parent.pid)
                   if b"spawn_main" in open(f"/proc/{p}/cmdline", "rb").read()]
    assert len(workers) == 2, "the workers did not start"
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in workers if alive(p)]
    for p in left:  # do not leave orphans behind a failure
        os.kill(p, signal.SIGKILL)
    assert not left


def test_a_slow_task_does_not_hold_back_the_tasks_after_it(tmp_path):
    """Under pool.map over chunks of 8 (2 workers x WINDOW_PER_WORKER) task 12 would start
    only after task 7 ended, so task 7 would time out."""
    work = functools.partial(wait_for_a_later_task, tmp_path / "marker", 12)
    assert list(ordered_map(work, range(16), print, (), workers=2)) == expected(16)


def nap(task: int) -> int:
    time.sleep(0.2)
    return task


def test_a_pool_stopped_early_leaves_no_thread_of_its_own():
    """The executor's manager and queue-feeder threads end before ordered_map returns:
    one still running at interpreter exit races the exit hook on its wake-up pipe."""
    for result in ordered_map(nap, itertools.count(), print, (), workers=2):
        if result == 3:
            break
    left = [t.name for t in threading.enumerate()
            if isinstance(t, _ExecutorManagerThread) or t.name == "QueueFeederThread"]
    assert left == []
