#!/usr/bin/env python3
"""Whether two `report.json`s say the same, timings aside: every scene's grasps and outcomes and
every row, with the keys that measure time (`*_ms`, `wall_s`, ...), the commit and the command line
left out, and any further keys named with --ignore (a field one side's version does not write).

    tools/compare_reports.py OLD/report.json NEW/report.json [--ignore touched]

How #47's refactor was shown to change nothing (docs/architecture.md): the same `graspsim run`
by the old and the new binary on default, unseen, household and pile, each detector, compared.
Exit status 1 where they differ, naming the first scene that does.
"""
import argparse
import json
import sys

TIMING = {"git_commit", "command_line", "wall_ms", "wall_s", "elapsed_s", "timings"}


def strip(x, ignore):
    if isinstance(x, dict):
        return {
            k: strip(v, ignore)
            for k, v in x.items()
            if not (k.endswith("_ms") or k in TIMING or k in ignore)
        }
    if isinstance(x, list):
        return [strip(v, ignore) for v in x]
    return x


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("--ignore", action="append", default=[], help="a further key to leave out")
    a = p.parse_args()
    old, new = (strip(json.load(open(f)), set(a.ignore)) for f in (a.old, a.new))
    scenes_old, scenes_new = old.pop("scenes", []), new.pop("scenes", [])
    old.pop("recording", None), new.pop("recording", None)
    same = True
    for s_old, s_new in zip(scenes_old, scenes_new):
        if s_old != s_new:
            print(f"scene {s_old.get('scene')!r} differs")
            same = False
            break
    if len(scenes_old) != len(scenes_new):
        print(f"{len(scenes_old)} scenes against {len(scenes_new)}")
        same = False
    if old != new:
        print("the rows or the run's identity differ")
        same = False
    if same:
        print(f"identical: {len(scenes_old)} scenes and every row, timings aside")
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
