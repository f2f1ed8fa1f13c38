"""The examples in examples/python run as the README shows them."""
import subprocess
import sys

from conftest import ROOT


def example(*args, timeout=600):
    done = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def test_the_numpy_detector_runs_on_the_default_suite(tmp_path):
    out = example("examples/python/numpy_detector.py", "--out", str(tmp_path))
    assert "all:  64 scenes" in out
    assert (tmp_path / "report.json").exists() and (tmp_path / "run.mcap").exists()


def test_the_first_grasp_walk_through_runs(tmp_path):
    out = example("examples/python/first_grasp.py", "scenes/default.toml", "3", "--out", str(tmp_path))
    assert "under typical uncertainty: p = " in out
    assert (tmp_path / "rgb.png").exists() or "matplotlib" not in out


def test_ray_shards_merge_into_the_unsharded_report(tmp_path):
    out = example(
        "examples/python/ray_shards.py", "scenes/default.toml", "--shards", "3", "--detector", "antipodal",
        "--out", str(tmp_path), "--check",
    )
    assert "3 shards as Ray tasks: 64 scenes" in out
    assert "merged report equals the unsharded run's: True" in out
