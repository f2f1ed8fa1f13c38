#!/usr/bin/env python3
"""A grasp detector in numpy alone, passed to graspsim.run as a Python function.

    python examples/python/numpy_detector.py                  # run it on scenes/default.toml
    python examples/python/numpy_detector.py scenes/unseen.toml --jobs 2

The detector reads the depth image: whatever stands more than 4 mm above the table is the
object; the jaws close across its narrowest direction through its centre of area, opened 10 px
wider than the object is along that line; two more candidates turn 30 degrees either way.

The same function also serves graspsim's external-detector protocol (`--serve`: JSON lines on
stdin and stdout), so the CLI can run it too, and the tests check that both ways give the same
report scene by scene:

    graspsim run scenes/default.toml --detector "external:python examples/python/numpy_detector.py --serve"
"""
import argparse
import json
import sys

import numpy as np


def detect(frame):
    """Rectangles (x, y, angle_deg, h, w, score), best first, from a graspsim.Frame (or anything
    with `.depth` in metres and `.camera["height_m"]`)."""
    depth = np.asarray(frame.depth, dtype=np.float64)
    above = frame.camera["height_m"] - depth
    ys, xs = np.nonzero((depth > 0) & (above > 0.004))
    if xs.size < 5:
        return []
    centre = np.array([xs.mean(), ys.mean()])
    offsets = np.stack([xs, ys], axis=1) - centre
    # The eigenvector of the smaller second moment is the object's narrow direction (u, v).
    _, axes = np.linalg.eigh(offsets.T @ offsets / xs.size)
    narrow = axes[:, 0]
    rectangles = []
    for turn, score in [(0.0, 1.0), (30.0, 0.6), (-30.0, 0.6)]:
        # Image angles turn anticlockwise with v pointing down, hence the minus on v.
        angle = np.degrees(np.arctan2(-narrow[1], narrow[0])) + turn
        a = np.radians(angle)
        along = np.array([np.cos(a), -np.sin(a)])
        across = np.array([np.sin(a), np.cos(a)])
        under_jaws = np.abs(offsets @ across) <= 8.0
        if not under_jaws.any():
            continue
        reach = offsets[under_jaws] @ along
        middle = (reach.min() + reach.max()) / 2.0
        x, y = centre + middle * along
        width = reach.max() - reach.min() + 1.0 + 10.0
        angle = (angle + 90.0) % 180.0 - 90.0
        rectangles.append((float(x), float(y), float(angle), 20.0, float(width), score))
    return rectangles


class _RequestFrame:
    """What one external-protocol request gives the detector: the depth and the camera."""

    def __init__(self, request):
        self.depth = np.load(request["depth_npy"]) if request.get("depth_npy") else np.zeros((1, 1))
        self.camera = request.get("camera") or {"height_m": 1.0}


def serve():
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        found = detect(_RequestFrame(request))[: max(1, request.get("top_k", 1))]
        keys = ("x", "y", "theta_deg", "h", "w", "score")
        print(json.dumps({"grasps": [dict(zip(keys, r)) for r in found]}), flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("suite", nargs="?", default="scenes/default.toml")
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--out", default="logs/run-numpy")
    parser.add_argument("--serve", action="store_true", help="speak the external-detector protocol")
    args = parser.parse_args()
    if args.serve:
        serve()
        return
    import graspsim

    report = graspsim.run(args.suite, detector=detect, jobs=args.jobs, out=args.out)
    for row in report["rows"]:
        print(
            f"{row['family']:>12}: {row['scenes']:3d} scenes, physical success "
            f"{row['physical_success_pct']:5.1f} %"
        )
    print(f"wrote {args.out}/report.json and {args.out}/report.html")


if __name__ == "__main__":
    main()
