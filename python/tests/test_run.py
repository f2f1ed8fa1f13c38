"""Whole runs from Python: built-in and callable detectors, their reports against the CLI's and
the external protocol's, determinism over worker counts, failures, recordings, shards and
batches of trials."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import graspsim
import numpy_detector
from conftest import ROOT, without_timings

SERVE = f"external:{sys.executable} examples/python/numpy_detector.py --serve"


def per_scene(report):
    return [(s["scene"], s["success"], s["grasps"], [e["outcome"]["reason"] for e in s["executed"]]) for s in report["scenes"]]


def test_the_report_is_report_json_and_equals_the_clis(tmp_path):
    report = graspsim.run("scenes/default.toml", detector="antipodal", shard="0/8", out=tmp_path / "py")
    written = json.loads((tmp_path / "py" / "shard-000-of-008" / "report.json").read_text())
    assert report == written
    assert report["scenes"] and report["rows"][-1]["scenes"] == 8
    binary = os.environ.get("GRASPSIM_BIN")
    if not binary:
        pytest.skip("GRASPSIM_BIN not set (the Rust test harness sets it)")
    cli = tmp_path / "cli"
    subprocess.run(
        [binary, "run", "scenes/default.toml", "--detector", "antipodal", "--shard", "0/8", "--out", str(cli)],
        check=True, capture_output=True, cwd=ROOT,
    )
    from_cli = json.loads((cli / "shard-000-of-008" / "report.json").read_text())
    assert without_timings(report) == without_timings(from_cli)


def test_a_callable_detector_equals_the_same_detector_run_as_an_external_process(tmp_path):
    called = graspsim.run("scenes/default.toml", detector=numpy_detector.detect, shard="1/8", out=tmp_path / "a", top_k=2)
    external = graspsim.run("scenes/default.toml", detector=SERVE, shard="1/8", out=tmp_path / "b", top_k=2)
    assert called["detector"] == "python:numpy_detector.detect"
    assert per_scene(called) == per_scene(external)
    assert without_timings(called) == without_timings(external)
    assert all(len(s["grasps"]) == 2 for s in called["scenes"])


def test_results_do_not_depend_on_jobs(small_suite, tmp_path):
    for detector in ["antipodal", numpy_detector.detect]:
        one = graspsim.run(small_suite, detector=detector, jobs=1, out=tmp_path / "1", record=False)
        two = graspsim.run(small_suite, detector=detector, jobs=2, out=tmp_path / "2", record=False)
        assert without_timings(one) == without_timings(two)
    # Without ground truth the rectangles are unjudged and physics alone decides.
    assert one["rows"][-1]["unjudged"] == 3 and one["rows"][-1]["rectangle_accuracy_pct"] is None


def test_a_detector_that_raises_or_answers_garbage_stops_the_run_naming_the_scene(small_suite, tmp_path):
    def raises(frame):
        raise RuntimeError("model not loaded")

    answers = {
        "raised RuntimeError: model not loaded": raises,
        "not a list": lambda frame: {"x": 1},
        "w = -3": lambda frame: [(10.0, 10.0, 0.0, 20.0, -3.0)],
        "5 or 6 numbers": lambda frame: [(10.0, 10.0)],
        "finite": lambda frame: [graspsim.Rectangle(1, 1, 0, 1, 1)] and [(float("nan"), 1.0, 0.0, 20.0, 30.0)],
    }
    for expected, detector in answers.items():
        with pytest.raises(graspsim.Error, match="scene cube") as e:
            graspsim.run(small_suite, detector=detector, out=tmp_path / "bad", jobs=1, record=False)
        assert expected in str(e.value)
    # The natural numpy answer, an N × 5 array, is taken as its rows.
    rows = graspsim.run(
        small_suite,
        detector=lambda frame: np.array([numpy_detector.detect(frame)[0][:5]], dtype=np.float64),
        out=tmp_path / "array",
        record=False,
    )
    assert len(rows["scenes"]) == 3
    # A detector that finds nothing is a failed scene, not an error, as on the command line.
    empty = graspsim.run(small_suite, detector=lambda frame: [], out=tmp_path / "empty", record=False)
    assert [s["success"] for s in empty["scenes"]] == [False, False, False]
    with pytest.raises(graspsim.Error):
        graspsim.run(small_suite, detector=42, out=tmp_path / "x")
    with pytest.raises(graspsim.Error, match="top_k"):
        graspsim.run(small_suite, detector="antipodal", top_k=0, out=tmp_path / "x")


def test_a_callable_sees_numpy_frames_and_its_rectangles_are_ranked_as_given(small_suite, tmp_path):
    seen = []

    def detector(frame):
        seen.append((frame.rgb.dtype, frame.rgb.shape, frame.depth.dtype, frame.camera["projection"]))
        found = numpy_detector.detect(frame)
        return [graspsim.Rectangle(*found[1])] + [found[0]]

    report = graspsim.run(small_suite, detector=detector, top_k=2, out=tmp_path / "r", jobs=1, record=False)
    assert seen == [(np.uint8, (224, 224, 3), np.float32, "orthographic")] * 3
    for s in report["scenes"]:
        assert s["grasps"][0]["score"] == pytest.approx(0.6) and s["grasps"][1]["score"] == 1.0


def test_a_recording_gives_its_trials_with_images(small_suite, tmp_path):
    report = graspsim.run(small_suite, detector="antipodal", top_k=2, out=tmp_path)
    rec = graspsim.Recording(report["recording"])
    assert rec.complete and len(rec) == sum(len(s["executed"]) for s in report["scenes"])
    assert rec.scenes == ["cube", "mixed", "families"]
    assert rec.metadata["graspsim"]["detector"] == "antipodal"
    trials = list(rec)
    assert [t["rank"] for t in trials] == [0, 1] * 3
    assert trials[0]["outcome"]["reason"] == report["scenes"][0]["executed"][0]["outcome"]["reason"]
    assert trials[0]["image"].dtype == np.uint8 and trials[0]["image"].shape == (224, 224, 3)
    assert rec[-1]["scene"] == "families"
    with pytest.raises(IndexError):
        rec[6]
    with pytest.raises(graspsim.Error, match="nothing.mcap"):
        graspsim.Recording(tmp_path / "nothing.mcap")


def test_shards_merge_into_the_unsharded_report(tmp_path):
    shards = [graspsim.run("scenes/default.toml", detector="antipodal", shard=f"{i}/3", out=tmp_path, record=False) for i in range(3)]
    merged = graspsim.merge(shards, out=tmp_path / "merged")
    whole = graspsim.run("scenes/default.toml", detector="antipodal", out=tmp_path / "whole", record=False)
    assert without_timings(merged) == without_timings(whole)
    assert (tmp_path / "merged" / "report.html").exists()
    from_files = graspsim.merge([tmp_path / f"shard-{i:03}-of-003" / "report.json" for i in range(3)])
    assert without_timings(from_files) == without_timings(merged)
    with pytest.raises(graspsim.Error, match="missing"):
        graspsim.merge(shards[:2])


def test_a_sampled_run_reports_p_success(small_suite, tmp_path):
    report = graspsim.run(small_suite, detector="antipodal", samples=4, uncertainty="calibrated", out=tmp_path, record=False)
    assert report["sampling"]["samples"] == 4
    for s in report["scenes"]:
        assert 0.0 <= s["p_success"] <= 1.0
    assert "p_success_mean_pct" in report["rows"][-1]


def test_a_batch_of_trials_from_a_list_or_a_file(tmp_path):
    lines = [
        {"id": "cube", "object": {"shape": "box", "size_m": [0.05, 0.05, 0.05], "mass_kg": 0.2},
         "grasps": [{"x_m": 0.0, "y_m": 0.0, "yaw_deg": 0.0, "opening_m": 0.07},
                    {"x_m": 0.2, "y_m": 0.2, "yaw_deg": 0.0, "opening_m": 0.07}]},
        {"id": "big", "object": {"shape": "box", "size_m": [0.12, 0.12, 0.05]},
         "grasps": [{"x_m": 0.0, "y_m": 0.0, "yaw_deg": 0.0, "opening_m": 0.08}]},
    ]
    results = graspsim.trials(lines, jobs=2)
    assert [r["id"] for r in results] == ["cube", "cube", "big"]
    assert [r["success"] for r in results] == [True, False, False]
    path = tmp_path / "batch.jsonl"
    path.write_text("".join(json.dumps(l) + "\n" for l in lines))
    again = graspsim.trials(str(path), jobs=1)
    assert [r["success"] for r in again] == [True, False, False]
    with pytest.raises(graspsim.Error, match="the list given>:1:"):
        graspsim.trials([{"id": "nothing"}])


INTERRUPTED_RUN = """
import os, signal, sys, threading, time
import graspsim

# A child of a test runner may start with SIGINT ignored (then Ctrl-C never reaches Python).
signal.signal(signal.SIGINT, signal.default_int_handler)

def slow(frame):
    time.sleep(0.05)
    return [(112.0, 112.0, 0.0, 20.0, 60.0)]

threading.Timer(0.8, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    graspsim.run("scenes/default.toml", detector=slow, jobs=1, out=sys.argv[1])
except KeyboardInterrupt:
    print("KeyboardInterrupt")
# The next run in the same interpreter is not stopped by the old Ctrl-C.
print(len(graspsim.run("scenes/default.toml", detector="antipodal", shard="0/8", out=sys.argv[1] + "-next", record=False)["scenes"]))
"""


def test_ctrl_c_stops_a_run_after_the_scenes_in_hand_leaving_its_report_and_recording(tmp_path):
    done = subprocess.run([sys.executable, "-c", INTERRUPTED_RUN, str(tmp_path / "r")], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["KeyboardInterrupt", "8"]
    assert "interrupted:" in done.stderr
    report = json.loads((tmp_path / "r" / "report.json").read_text())
    assert report["interrupted"] and 0 < len(report["scenes"]) < 64
    rec = graspsim.Recording(tmp_path / "r" / "run.mcap")
    assert rec.complete and rec.scenes == [s["scene"] for s in report["scenes"]]


def test_a_count_of_samples_below_one_is_an_error_everywhere(small_suite, tmp_path):
    for n in (-3, 0):
        with pytest.raises(graspsim.Error, match="samples must be at least 1"):
            graspsim.run(small_suite, detector="antipodal", samples=n, out=tmp_path / "x", record=False)
        with pytest.raises(graspsim.Error, match="samples must be at least 1"):
            graspsim.trials([], samples=n)
