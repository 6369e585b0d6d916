"""The heap setting keeps freed blocks: a large temporary allocated again faults no pages."""

from __future__ import annotations

import subprocess
import sys

import pytest

from segmentation.heap import keep_freed_memory

# A fresh process allocates and frees a 64 MB array ten times and prints its minor page
# faults over the nine after the first, with the setting (argv 1) or as glibc ships.
PROBE = """
import resource, sys
import numpy as np
from segmentation.heap import keep_freed_memory
if sys.argv[1] == "1":
    assert keep_freed_memory()
np.ones(1 << 24, np.float32).sum()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(9):
    np.ones(1 << 24, np.float32).sum()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def faults(keep: bool) -> int:
    done = subprocess.run([sys.executable, "-c", PROBE, "1" if keep else "0"],
                          capture_output=True, text=True, check=True)
    return int(done.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_a_freed_block_is_reused_without_faulting_its_pages_in_again():
    assert keep_freed_memory()
    shipped, kept = faults(False), faults(True)
    assert shipped > 9 * 100  # each array mapped anew and faulted in (4896 measured here)
    assert kept < shipped / 10
