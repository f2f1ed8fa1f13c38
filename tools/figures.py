#!/usr/bin/env python3
"""Tabulates tools/remeasure.sh's runs (logs/rm/ by default) as the Markdown tables of
docs/run.md: the detectors per suite, the six seeds, the 2F-85, clutter and the cameras. Run
after remeasure.sh: `python3 tools/figures.py [logs/rm]`."""
import json
import re
import sys
from pathlib import Path

R = Path(sys.argv[1] if len(sys.argv) > 1 else "logs/rm")


def overall(name):
    p = R / name / "report.json"
    if not p.exists():
        return None
    return json.loads(p.read_text())["rows"][-1]


def wall_s(name):
    t = R / f"{name}.txt"
    m = re.findall(r"([0-9.]+) s wall", t.read_text()) if t.exists() else []
    return float(m[-1]) if m else None


def pct(v):
    return "–" if v is None else f"{v:.1f} %"


print("| suite | detector | K | physical success | graspable | rectangle accuracy | "
      "rect-only / phys-only | faults | detect ms | trial ms | ms per scene |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for s in ["default", "unseen", "household"]:
    for d, k in [("pso-cnn", 1), ("pso-cnn", 3), ("grid-cnn", 1), ("antipodal", 1),
                 ("antipodal", 3), ("random", 1)]:
        name = f"run-{s}-{d}-k{k}"
        a = overall(name)
        if a is None:
            continue
        wall = wall_s(name)
        per = "–" if wall is None else f"{1000 * wall / a['scenes']:.0f}"
        print(f"| `{s}` | `{d}` | {k} | {pct(a['physical_success_pct'])} | "
              f"{pct(a.get('graspable_success_pct'))} | {pct(a.get('rectangle_accuracy_pct'))} | "
              f"{a['rectangle_only']} / {a['physics_only']} | {a['faults']} + {a['faulted_grasps']} | "
              f"{a['mean_detect_ms']:.1f} | {a['mean_trial_ms']:.1f} | {per} |")

print()
print("| suite | seeds 0–5: physical success | graspable | rectangle accuracy | per seed |")
print("|---|---|---|---|---|")
for s in ["default", "unseen", "household"]:
    rows = [overall(f"run-{s}-pso-cnn-k1")] + [overall(f"seed-{s}-{i}") for i in range(1, 6)]
    rows = [r for r in rows if r is not None]
    if not rows:
        continue
    mean = lambda key: sum(r.get(key) or 0 for r in rows) / len(rows)
    each = " / ".join(f"{r['physical_success_pct']:.1f}" for r in rows)
    print(f"| `{s}` | {mean('physical_success_pct'):.1f} % | {mean('graspable_success_pct'):.1f} % | "
          f"{mean('rectangle_accuracy_pct'):.1f} % | {each} |")

print()
print("| 2F-85 on `default-2f85` | physical success | graspable | rectangle accuracy | faults |")
print("|---|---|---|---|---|")
for d in ["pso-cnn", "antipodal", "grid-cnn", "random"]:
    a = overall(f"run-default-2f85-{d}")
    if a is not None:
        print(f"| `{d}` | {pct(a['physical_success_pct'])} | {pct(a.get('graspable_success_pct'))} | "
              f"{pct(a.get('rectangle_accuracy_pct'))} | {a['faults']} + {a['faulted_grasps']} |")

print()
print("| clutter | detector | rounds | cleared | grasp success | attempts per round | faults |")
print("|---|---|---|---|---|---|---|")
for s in ["pile", "packed"]:
    for d in ["pso-cnn", "antipodal", "random"]:
        a = overall(f"clutter-{s}-{d}")
        if a is not None:
            print(f"| `{s}` | `{d}` | {a.get('rounds')} | {pct(a.get('cleared_pct'))} | "
                  f"{pct(a.get('grasp_success_pct'))} | {a.get('attempts_per_round') or 0:.2f} | "
                  f"{a['faults']} + {a['faulted_grasps']} |")

print()
print("| camera suite | pso-cnn seeds 0 / 1 / 2 | pso-cnn top-3 | antipodal | antipodal top-3 |")
print("|---|---|---|---|---|")
for s in ["cornell-like", "cornell-like-clean"]:
    seeds = [overall(f"cam-{s}-pso1-{i}") for i in range(3)]
    cells = [" / ".join(pct(r["physical_success_pct"]) if r else "–" for r in seeds)]
    for n in ["pso3", "anti1", "anti3"]:
        a = overall(f"cam-{s}-{n}")
        cells.append(pct(a["physical_success_pct"]) if a else "–")
    print(f"| `{s}` | " + " | ".join(cells) + " |")
