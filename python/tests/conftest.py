"""The package's tests run from the repository root (the suites' and models' relative paths are
the README's), whatever folder pytest was started in."""
import os
import pathlib
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "python"))

# A small suite with two scenes and no ground truth: physics alone judges it.
SMALL = """name = "small"
seed = 9
[[scenes]]
name = "cube"
[[scenes.objects]]
shape = "box"
size_m = [0.05, 0.04, 0.05]
yaw_deg = 30
mass_kg = 0.1
[[scenes]]
name = "wide"
[[scenes.objects]]
shape = "box"
size_m = [0.11, 0.1, 0.04]
"""


@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


@pytest.fixture
def small_suite(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL.replace('name = "small"', f'name = "small"\ngripper = "{ROOT}/robots/parallel_jaw.toml"'))
    return path


TIMINGS = ("detect_ms", "trial_ms", "wall_ms", "mean_detect_ms", "mean_trial_ms", "millis")


def without_timings(report):
    """A report less what differs between equal runs: timings, command lines, where it wrote."""

    def strip(v):
        if isinstance(v, dict):
            return {k: strip(x) for k, x in v.items() if k not in TIMINGS}
        if isinstance(v, list):
            return [strip(x) for x in v]
        return v

    drop = ("command_line", "recording", "recordings", "shard", "detector")
    return strip({k: v for k, v in report.items() if k not in drop})
