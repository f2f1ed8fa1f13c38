"""Suites, settled scenes, frames as numpy, rectangles, detection and single trials."""
import math

import numpy as np
import pytest

import graspsim
from conftest import without_timings


@pytest.fixture(scope="module")
def scene():
    return graspsim.Suite("scenes/default.toml").settle("boxes-000")


def test_a_suite_lists_its_scenes_and_settles_them_by_name_or_index():
    suite = graspsim.Suite("scenes/default.toml")
    assert len(suite) == 64 == len(suite.scene_names)
    assert suite.name == "default" and suite.scene_names[0] == "boxes-000"
    assert suite.settle(0).name == "boxes-000"
    assert suite.settle(-1).name == suite.scene_names[-1]
    assert suite.settle("cylinders-000").index == suite.scene_names.index("cylinders-000")
    with pytest.raises(IndexError):
        suite.settle(64)
    with pytest.raises(graspsim.Error, match="no-such-scene"):
        suite.settle("no-such-scene")


def test_bad_suite_files_raise_graspsim_errors_naming_the_file(tmp_path):
    with pytest.raises(graspsim.Error, match="missing.toml"):
        graspsim.Suite("missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[[scenes]]\nname = "x"\n[[scenes.objects]]\nshape = "box"\nsize_m = [0.05, -1, 0.05]\n')
    with pytest.raises(graspsim.Error, match="bad.toml") as e:
        graspsim.Suite(str(bad))
    assert isinstance(e.value, ValueError)
    with pytest.raises(graspsim.Error):
        graspsim.Suite(42)


def test_a_frame_is_numpy_of_the_right_types_shapes_and_mapping(scene):
    frame = scene.render()
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (224, 224, 3)
    assert frame.depth.dtype == np.float32 and frame.depth.shape == (224, 224)
    # One copy per array: the same array every time it is asked for.
    assert frame.rgb is frame.rgb and frame.depth is frame.depth
    cam = frame.camera
    assert cam["projection"] == "orthographic" and cam["K"] is None
    # Looking straight down at an object on the table: the table reads the camera's height, the
    # object stands nearer.
    assert frame.depth[0, 0] == pytest.approx(cam["height_m"], abs=1e-4)
    assert frame.depth.min() < cam["height_m"] - 0.01
    assert frame.rgb.std() > 1.0
    centre = frame.rectangle_to_world(graspsim.Rectangle(111.5, 111.5, 30.0, 20.0, 40.0))
    assert centre["x_m"] == pytest.approx(0.0, abs=1e-6) and centre["y_m"] == pytest.approx(0.0, abs=1e-6)
    assert centre["yaw_deg"] == pytest.approx(30.0) and centre["opening_m"] == pytest.approx(0.04)
    # A rectangle 10 px right of the centre is 10 mm along world +x.
    right = frame.rectangle_to_world((121.5, 111.5, 0.0, 20.0, 40.0))
    assert right["x_m"] == pytest.approx(0.010, abs=1e-6)


def test_rectangles_are_checked():
    r = graspsim.Rectangle(10, 20, 30, 5, 40, score=0.5)
    assert r.to_tuple() == (10, 20, 30, 5, 40, 0.5) and r == graspsim.Rectangle(10, 20, 30, 5, 40, 0.5)
    for bad in [(10, 20, 30, 5, 0), (10, 20, 30, -1, 40), (math.nan, 20, 30, 5, 40)]:
        with pytest.raises(graspsim.Error):
            graspsim.Rectangle(*bad)


def test_detectors_return_ranked_rectangles_reproducibly(scene):
    frame = scene.render()
    rects = graspsim.detect(frame, detector="antipodal", top_k=3)
    assert 1 <= len(rects) <= 3 and all(isinstance(r, graspsim.Rectangle) for r in rects)
    a = graspsim.detect(frame, top_k=2, seed=5)
    b = graspsim.detect(frame, top_k=2, seed=5)
    assert a == b and a[0].score >= a[-1].score
    assert all(r.w <= frame.max_opening_px + 1e-3 for r in a)
    with pytest.raises(graspsim.Error, match="unknown detector"):
        graspsim.detect(frame, detector="nonsense")
    with pytest.raises(graspsim.Error, match="top_k"):
        graspsim.detect(frame, top_k=0)
    with pytest.raises(graspsim.Error, match="nowhere.safetensors"):
        graspsim.detect(frame, model="nowhere.safetensors")


def test_a_grasp_is_tried_on_a_fresh_copy_each_time(scene):
    frame = scene.render()
    best = graspsim.detect(frame, detector="antipodal")[0]
    first = scene.try_grasp(best)
    assert first.success and first.reason == "held" and bool(first)
    assert 0.0 < first.closing_width_m < 0.085 and first.lift_m > 0.1 and first.peak_grip_force_n > 0
    again = scene.try_grasp(best)
    assert again.to_dict()["outcome"]["final_poses"] == first.to_dict()["outcome"]["final_poses"]
    # The same grasp given in world coordinates is the same trial.
    world = scene.try_grasp(frame.rectangle_to_world(best))
    assert (world.success, world.closing_width_m) == (first.success, first.closing_width_m)
    # A grasp far off the object closes on nothing.
    missed = scene.try_grasp({"x_m": 0.09, "y_m": -0.09, "yaw_deg": 0.0, "opening_m": 0.05})
    assert not missed.success and missed.reason == "empty"
    for bad in [(1, 2), "up", {"x_m": 0.0}]:
        with pytest.raises(graspsim.Error):
            scene.try_grasp(bad)


def test_nothing_a_grasp_says_is_dropped_or_taken_past_the_hand(scene):
    top_down = {"x_m": 0.0, "y_m": 0.0, "yaw_deg": 20.0, "opening_m": 0.07}
    # A 6-DoF grasp is refused by name, not tried as the top-down one it contains.
    slanted = dict(top_down, pitch_deg=90, roll_deg=45, approach=[1, 0, 0], orientation_xyzw=[0.7, 0, 0, 0.7])
    with pytest.raises(graspsim.Error, match="6-DoF"):
        scene.try_grasp(slanted)
    # An unknown key is an error naming it, in Python's terms (no JSON positions).
    with pytest.raises(graspsim.Error, match="opening_mm") as e:
        scene.try_grasp(dict(top_down, opening_mm=70))
    assert "line 1" not in str(e.value)
    with pytest.raises(graspsim.Error, match="NaN"):
        scene.try_grasp(dict(top_down, x_m=float("nan")))
    # Off the table, or samples that are no count of trials.
    with pytest.raises(graspsim.Error, match="off the table"):
        scene.try_grasp((1e6, 0, 90, 0.05))
    for n in (-3, 0):
        with pytest.raises(graspsim.Error, match="samples must be at least 1"):
            scene.try_grasp(top_down, samples=n)
    # Wider than the hand: tried at its widest, and said so.
    wide = scene.try_grasp(dict(top_down, opening_m=0.5)).to_dict()
    assert wide["grasp"]["opening_m"] == pytest.approx(0.08)
    assert "wider than the hand opens" in wide["note"]


def test_samples_under_uncertainty_give_a_probability(scene):
    best = graspsim.detect(scene.render(), detector="antipodal")[0]
    o = scene.try_grasp(best, samples=8, uncertainty="typical")
    assert o.samples == 8 and 0 <= o.held <= 8 and o.p_success == pytest.approx(o.held / 8)
    lo, hi = o.p_success_ci95
    assert lo <= o.p_success <= hi
    assert sum(o.failures.values()) == 8 - o.held
    assert o.to_dict()["trials"][0]["sample"] == 0
    again = scene.try_grasp(best, samples=8, uncertainty="typical")
    assert without_timings(again.to_dict()) == without_timings(o.to_dict())
    with pytest.raises(graspsim.Error, match="wobbly"):
        scene.try_grasp(best, samples=4, uncertainty="wobbly")
    assert scene.try_grasp(best).p_success is None


def test_a_pinhole_frame_has_its_intrinsics_and_maps_through_its_depth():
    scene = graspsim.Suite("scenes/cornell-like.toml").settle(0)
    frame = scene.render()
    cam = frame.camera
    assert cam["projection"] == "pinhole" and cam["K"].shape == (3, 3) and cam["K"][2, 2] == 1.0
    fx, cx, cy = cam["K"][0, 0], cam["K"][0, 2], cam["K"][1, 2]
    assert frame.rgb.shape == (cam["height_px"], cam["width_px"], 3)
    # The ray through the principal point meets the table under the camera.
    u, v = cx, cy
    below = frame.rectangle_to_world((u, v, 0.0, 20.0, 40.0))
    if not cam.get("tilt_deg"):
        assert below["x_m"] == pytest.approx(cam["center_m"][0], abs=2e-3)
        assert below["y_m"] == pytest.approx(cam["center_m"][1], abs=2e-3)
    assert fx > 0 and below["opening_m"] > 0


def test_a_grasp_from_any_direction_is_a_pose_in_a_convention():
    import numpy as np

    suite_text = (
        'name = "t"\n[[scenes]]\nname = "bottle"\n[[scenes.objects]]\nshape = "cylinder"\n'
        "radius_m = 0.03\nheight_m = 0.2\nmass_kg = 0.5\n"
    )
    import pathlib
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / "s.toml"
        path.write_text(suite_text)
        bottle = graspsim.Suite(path).settle("bottle")
        # graspnet's frame from the side: approach along its x, closing along its y.
        side = np.eye(4)
        side[2, 3] = 0.1
        held = bottle.try_grasp(pose=side, opening=0.075, convention="graspnet")
        assert held.success and held.reason == "held"
        # The same frame in graspsim's terms, as x, y, z and a quaternion (x, y, z, w).
        same = bottle.try_grasp(pose=[0, 0, 0.1, -0.5, -0.5, 0.5, 0.5], opening=0.075)
        assert same.reason == held.reason and abs(same.lift_m - held.lift_m) < 1e-3
        stretched = side.copy()
        stretched[0, 0] = 2.0
        with pytest.raises(graspsim.Error, match="not a rotation"):
            bottle.try_grasp(pose=stretched, opening=0.075)
        with pytest.raises(graspsim.Error, match="unknown grasp-frame convention"):
            bottle.try_grasp(pose=side, opening=0.075, convention="franka")
        with pytest.raises(graspsim.Error, match="opening"):
            bottle.try_grasp(pose=side)
