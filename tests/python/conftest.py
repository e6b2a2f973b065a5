import glob
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest


def robots_dir() -> str:
    """The robots shipped by the PyPI package example-robot-data (installed via cmeel)."""
    hits = glob.glob(sys.prefix + "/lib/python3*/site-packages/cmeel.prefix/share/example-robot-data/robots")
    if not hits:
        raise RuntimeError("example-robot-data is not installed in this environment")
    return hits[0]


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


def killed_run(args, mcap: pathlib.Path, size: int) -> None:
    """Starts the CLI with `args`, and SIGKILLs it once its log `mcap` has `size` bytes (or
    after 60 s): a run killed mid-way, as a crash would leave it."""
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and (not mcap.exists() or mcap.stat().st_size < size):
        time.sleep(0.1)
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
