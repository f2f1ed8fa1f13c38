#!/usr/bin/env python3
"""An external detector for graspsim, in Python with numpy only: antipodal grasps from the depth
image. The protocol (docs/external-detectors.md): one JSON request per line on stdin, one JSON
answer per line on stdout, until stdin closes.

    graspsim run scenes/default.toml --detector "external:python3 examples/detectors/depth_antipodal.py"

The object is whatever stands more than 4 mm above the table; the grasp closes across its short
axis through its centre, opened 12 px wider than it is there; further grasps turn 20° each way.
"""
import json
import sys

import numpy as np


def detect(request):
    if not request.get("depth_npy"):
        return []
    depth_m = np.load(request["depth_npy"]).astype(np.float64)  # metres, 0 where nothing was hit
    camera = request.get("camera")
    if camera:
        table = camera["height_m"]
    else:
        border = np.concatenate([depth_m[:4].ravel(), depth_m[-4:].ravel(), depth_m[:, :4].ravel(), depth_m[:, -4:].ravel()])
        border = border[border > 0]
        table = float(np.median(border)) if border.size else 1.0
    mask = (depth_m > 0) & (table - depth_m > 0.004)
    v, u = np.nonzero(mask)
    if u.size < 5:
        return []
    cu, cv = u.mean(), v.mean()
    cov = np.cov(np.stack([u - cu, v - cv]))
    values, vectors = np.linalg.eigh(cov)
    minor = vectors[:, 0]  # the short axis, in (u, v)
    grasps = []
    for turn in [0.0, 20.0, -20.0, 40.0, -40.0][: max(1, request.get("top_k", 1))]:
        # Image angles are anticlockwise with v pointing down.
        theta = np.degrees(np.arctan2(-minor[1], minor[0])) + turn
        t = np.radians(theta)
        d = np.array([np.cos(t), -np.sin(t)])
        n = np.array([np.sin(t), np.cos(t)])
        rel = np.stack([u - cu, v - cv], axis=1)
        band = np.abs(rel @ n) <= 10.0
        if not band.any():
            continue
        s = rel[band] @ d
        lo, hi = s.min() - 0.5, s.max() + 0.5
        mid = (lo + hi) / 2
        theta = (theta + 90.0) % 180.0 - 90.0
        grasps.append({
            "x": float(cu + mid * d[0]), "y": float(cv + mid * d[1]), "theta_deg": float(theta),
            "h": 20.0, "w": float(hi - lo + 12.0), "score": float(1.0 - abs(turn) / 90.0),
        })
    return grasps


def main():
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        # stdout carries only answers, one line each; logs go to stderr.
        if "-v" in sys.argv:
            print(f"detecting on {request['image']}", file=sys.stderr)
        print(json.dumps({"grasps": detect(request)}), flush=True)


if __name__ == "__main__":
    main()
