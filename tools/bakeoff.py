#!/usr/bin/env python3
"""Tabulates tools/bakeoff.sh's runs (logs/bake/ by default) as the Markdown tables of
docs/uncertainty.md: nominal success, mean p with its interval and robust success per suite and
detector, then the interval's width as the samples grow."""
import json
import sys
from pathlib import Path

B = Path(sys.argv[1] if len(sys.argv) > 1 else "logs/bake")
SUITES = ["default", "unseen", "household", "pile", "packed"]
DETECTORS = ["pso-cnn", "antipodal", "grid-cnn", "random"]


def overall(path):
    r = json.loads(path.read_text())
    return r, r["rows"][-1]


print("| suite | detector | nominal | mean p (95 %) | robust (p ≥ 0.9) |")
print("|---|---|---|---|---|")
for s in SUITES:
    for d in DETECTORS:
        p = B / f"{s}-{d}" / "report.json"
        if not p.exists():
            continue
        _, a = overall(p)
        lo, hi = a["p_success_mean_ci95_pct"]
        print(
            f"| `{s}` | `{d}` | {a['physical_success_pct']:.1f} % | "
            f"{a['p_success_mean_pct']:.1f} % ({lo:.1f}–{hi:.1f}) | {a['robust_success_pct']:.1f} % |"
        )
print()
print("| samples | mean p | 95 % interval | width | robust |")
print("|---|---|---|---|---|")
for n, p in [(4, "n4"), (8, "n8"), (16, "default-pso-cnn"), (32, "n32"), (64, "n64")]:
    f = B / p / "report.json"
    if not f.exists():
        continue
    _, a = overall(f)
    lo, hi = a["p_success_mean_ci95_pct"]
    print(f"| {n} | {a['p_success_mean_pct']:.1f} % | {lo:.1f}–{hi:.1f} | {hi - lo:.1f} points | {a['robust_success_pct']:.1f} % |")
