#!/usr/bin/env python3
"""A first grasp, step by step, as one would in a notebook: settle a scene, look at it, detect,
try the best grasp once and then under the robot's uncertainty.

    python examples/python/first_grasp.py [SUITE] [SCENE] [--out DIR]

With matplotlib installed it shows the image with the rectangles; without, it writes the frame's
PNGs (rgb, depth, mask, camera.json) into --out.
"""
import argparse

import numpy as np

import graspsim


def corners(r):
    """A rectangle's four corners in pixels (v down; angles anticlockwise in the image)."""
    a = np.radians(r.angle_deg)
    along, across = np.array([np.cos(a), -np.sin(a)]), np.array([np.sin(a), np.cos(a)])
    c = np.array([r.x, r.y])
    return [c + sw * r.w / 2 * along + sh * r.h / 2 * across for sw, sh in [(-1, -1), (1, -1), (1, 1), (-1, 1)]]


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("suite", nargs="?", default="scenes/default.toml")
    p.add_argument("scene", nargs="?", default="0")
    p.add_argument("--out", default="logs/first-grasp")
    args = p.parse_args()

    suite = graspsim.Suite(args.suite)
    print(suite, "->", suite.scene_names[:4], "...")
    scene = suite.settle(int(args.scene) if args.scene.isdigit() else args.scene)
    print(scene, scene.settle_report["at_rest"])

    frame = scene.render()
    print(frame, frame.rgb.shape, frame.rgb.dtype, frame.depth.dtype, frame.camera["projection"])
    print("table at", frame.camera["height_m"], "m; nearest point", float(frame.depth[frame.depth > 0].min()), "m")

    rects = graspsim.detect(frame, detector="antipodal", top_k=3)
    for r in rects:
        print(" ", r, "->", frame.rectangle_to_world(r))

    try:
        import matplotlib.pyplot as plt

        plt.imshow(frame.rgb)
        for r in rects:
            xy = np.array(corners(r) + corners(r)[:1])
            plt.plot(xy[:, 0], xy[:, 1], "-")
        plt.title(scene.name)
        plt.show()
    except ImportError:
        frame.write(args.out)
        print(f"(no matplotlib) wrote {args.out}/rgb.png, depth.png, mask.png and camera.json")

    once = scene.try_grasp(rects[0])
    print("once:", once)
    robust = scene.try_grasp(rects[0], samples=16, uncertainty="typical")
    lo, hi = robust.p_success_ci95
    print(f"under typical uncertainty: p = {robust.p_success:.2f} ({lo:.2f}-{hi:.2f}), failures {robust.failures}")


if __name__ == "__main__":
    main()
