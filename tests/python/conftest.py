import glob
import sys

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
