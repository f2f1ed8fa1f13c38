"""The package's tests run from the repository root (the suites' and models' relative paths are
the README's), whatever folder pytest was started in."""
import os
import pathlib
import sys

import pytest

import graspsim

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "python"))

@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


@pytest.fixture
def small_suite():
    """The bundled three-scene suite (a cube; four primitives; five family objects), which has no
    ground truth: physics alone judges it."""
    return "scenes/examples.toml"


# Reports compare without what differs between equal runs.
without_timings = graspsim.without_timings
