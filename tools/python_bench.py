#!/usr/bin/env python3
"""The Python package's speed against the command line's, as a table.

    cargo build --release && pip install ./python
    python tools/python_bench.py [--suite scenes/default.toml] [--repeats 3]

1. `graspsim.run` with a built-in detector against `graspsim run` (the same suite, detector,
   seed and outputs), wall time median over the repeats, run alternately so that the machine's
   drift falls on both.
2. A Python callable's overhead per scene: the detector time the run reports for a callable that
   asks for both arrays (frame to numpy) and returns a fixed rectangle (and back), one worker, so
   that no worker waits for the GIL.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import graspsim


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", default="scenes/default.toml")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--binary", default="target/release/graspsim")
    args = p.parse_args()
    if not os.path.exists(args.binary):
        sys.exit(f"{args.binary} not found: cargo build --release first")
    out = tempfile.mkdtemp(prefix="graspsim-bench-")
    print(f"| detector | `graspsim run` (s) | `graspsim.run` (s) | Python ÷ CLI |")
    print("|---|---|---|---|")
    for detector in ["pso-cnn", "antipodal"]:
        cli, py = [], []
        for _ in range(args.repeats):
            cli.append(timed(lambda: subprocess.run(
                [args.binary, "run", args.suite, "--detector", detector, "--out", f"{out}/cli"],
                check=True, capture_output=True)))
            py.append(timed(lambda: graspsim.run(args.suite, detector=detector, out=f"{out}/py")))
        c, q = statistics.median(cli), statistics.median(py)
        print(f"| {detector} | {c:.2f} | {q:.2f} | {q / c:.3f} |")

    fixed = (111.5, 111.5, 0.0, 20.0, 60.0, 1.0)

    def arrays_only(frame):
        frame.rgb, frame.depth
        return [fixed]

    reports = [graspsim.run(args.suite, detector=arrays_only, jobs=1, record=False, out=f"{out}/callable")
               for _ in range(args.repeats)]
    per_scene = [s["detect_ms"] for r in reports for s in r["scenes"]]
    print()
    print("| callable detector, one worker | per scene |")
    print("|---|---|")
    print(f"| frame to numpy (rgb and depth) and a rectangle back, median | {statistics.median(per_scene):.3f} ms |")
    print(f"| the same, 95th percentile | {sorted(per_scene)[int(0.95 * (len(per_scene) - 1))]:.3f} ms |")


if __name__ == "__main__":
    main()
