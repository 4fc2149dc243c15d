#!/usr/bin/python3
"""Start-up benchmark (issue 20): where `reglab run` spends its wall time outside
the registration's stages, on a pair of 12-thousand-point real scans.

The pair: data/mosd/learn0.pcd (a Kinect tabletop scene) randomly subsampled to
12000 points (fixed seed), and that cloud moved by 5 degrees about z and 2 cm.
Each command runs RUNS times; the median wall time is reported:

  process        `reglab --version`: the executable and its libraries loaded
  plugins        `reglab plugins`: every plugin library loaded
  validate       `reglab validate PIPELINE`: plugins the pipeline names, YAML parsed
  run            `reglab run PIPELINE --source S --target T --json`
  stages         run's own timings_s.total (Pipeline::run, file I/O excluded)

and run's time outside its stages (run - stages). Reading the clouds and writing
the JSON is that minus validate's time; it is left unprinted, being a difference
of medians smaller than their noise (it came out negative on a loaded machine).

Usage: bench/startup.py REGLAB [RUNS] [PIPELINE]   (run from the repository root)
BASELINE=OTHER_REGLAB (environment) times another build in the same runs,
interleaved, and prints the ratio of each line (this build / the baseline).
"""
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import open3d as o3d

REGLABS = [sys.argv[1]] + ([os.environ["BASELINE"]] if os.environ.get("BASELINE") else [])
RUNS = int(sys.argv[2]) if len(sys.argv) > 2 else 10
PIPELINE = sys.argv[3] if len(sys.argv) > 3 else "pipelines/default.yaml"
POINTS = 12000


def make_pair(work):
    pc = o3d.io.read_point_cloud("data/mosd/learn0.pcd", remove_nan_points=True, remove_infinite_points=True)
    rng = np.random.default_rng(7)
    pts = np.asarray(pc.points)[rng.choice(len(pc.points), POINTS, replace=False)]
    src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    a = np.radians(5)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T[0, 3] = 0.02
    tgt = o3d.geometry.PointCloud(src).transform(T)
    paths = os.path.join(work, "source.pcd"), os.path.join(work, "target.pcd")
    for path, cloud in zip(paths, (src, tgt)):
        o3d.io.write_point_cloud(path, cloud, write_ascii=False)
    return paths


def wall(reglab, args):
    t0 = time.perf_counter()
    p = subprocess.run([reglab, "-q"] + args, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        sys.exit(f"{' '.join(args)}: exit {p.returncode}: {p.stderr.strip()[:300]}")
    return seconds, p.stdout


def main():
    with tempfile.TemporaryDirectory() as work:
        src, tgt = make_pair(work)
        commands = {"process": ["--version"], "plugins": ["plugins"], "validate": ["validate", PIPELINE],
                    "run": ["run", PIPELINE, "--source", src, "--target", tgt, "--json"]}
        keys = list(commands) + ["stages"]
        times = {(b, k): [] for b in REGLABS for k in keys}
        for _ in range(RUNS):  # interleaved, so drift of the machine hits every command alike
            for b in REGLABS:
                for k, args in commands.items():
                    seconds, out = wall(b, args)
                    times[(b, k)].append(seconds)
                    if k == "run":
                        times[(b, "stages")].append(json.loads(out)["timings_s"]["total"])
        med = {bk: statistics.median(v) for bk, v in times.items()}
    print(f"start-up benchmark: {PIPELINE}, two {POINTS}-point scans, median of {RUNS} runs (wall seconds)")
    print(f"  {'':22s}" + "".join(f" {b[-28:]:>28s}" for b in REGLABS) + ("   ratio" if len(REGLABS) > 1 else ""))
    rows = [(k, lambda b, k=k: med[(b, k)]) for k in keys]
    rows.append(("run outside stages", lambda b: med[(b, "run")] - med[(b, "stages")]))
    for name, value in rows:
        line = f"  {name:22s}" + "".join(f" {value(b):28.3f}" for b in REGLABS)
        if len(REGLABS) > 1 and value(REGLABS[1]) > 0:
            line += f"   {value(REGLABS[0]) / value(REGLABS[1]):5.2f}"
        print(line)

if __name__ == "__main__":
    main()
