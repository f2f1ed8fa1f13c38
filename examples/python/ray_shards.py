#!/usr/bin/env python3
"""A suite's shards as Ray tasks, merged into one report by `graspsim merge`'s rules.

    python examples/python/ray_shards.py scenes/default.toml --shards 4 --detector antipodal
    python examples/python/ray_shards.py scenes/default.toml --address auto   # an existing cluster

Each task runs one shard (`graspsim.run(..., shard="I/N")`) on whichever node Ray gives it and
returns its report; the driver merges them. The merged report equals the unsharded run's but for
timings and command lines (--check runs the suite once more, unsharded, and compares).
Paths are made absolute, so a worker finds the suite whatever its working folder; on a cluster
of several machines the repository (suite, models, robots) must be at the same path on each.
"""
import argparse
import os
import sys

import ray

import graspsim


@ray.remote
def run_shard(suite, shard, detector, out, cwd):
    os.chdir(cwd)  # the suite's relative paths (models/, robots/) are the driver's
    return graspsim.run(suite, detector=detector, shard=shard, out=out, jobs=1)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("suite", nargs="?", default="scenes/default.toml")
    p.add_argument("--shards", type=int, default=4)
    p.add_argument("--detector", default="antipodal")
    p.add_argument("--out", default="logs/ray")
    p.add_argument("--address", default=None, help="a running cluster (default: start a local one)")
    p.add_argument("--num-cpus", type=int, default=2)
    p.add_argument("--check", action="store_true", help="compare with the unsharded run")
    args = p.parse_args()

    suite, out, cwd = os.path.abspath(args.suite), os.path.abspath(args.out), os.getcwd()
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False, log_to_driver=False)
    tasks = [run_shard.remote(suite, f"{i}/{args.shards}", args.detector, out, cwd) for i in range(args.shards)]
    reports = ray.get(tasks)
    merged = graspsim.merge(reports, out=os.path.join(out, "merged"))
    overall = merged["rows"][-1]
    print(f"{args.shards} shards as Ray tasks: {overall['scenes']} scenes, physical success {overall['physical_success_pct']:.1f} %")
    print(f"wrote {out}/merged/report.json and report.html")
    if args.check:
        whole = graspsim.run(suite, detector=args.detector, out=os.path.join(out, "whole"))
        same = graspsim.without_timings(whole) == graspsim.without_timings(merged)
        print("merged report equals the unsharded run's:", same)
        if not same:
            sys.exit(1)


if __name__ == "__main__":
    main()
