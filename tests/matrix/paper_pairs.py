#!/usr/bin/python3
"""The sixteen pipelines/paper/ combinations on the real pairs (issue 22): each
pipeline runs, exactly as shipped, with `reglab run PIPELINE --source S --target T
[--truth F] --json` on

  moved-X       a real scan moved by 40 degrees about z and 1.5 m along x (the moved
                copies of bench/partial_overlap.py: fragment.pcd and the three mOSD
                scenes; and capture0001, the matrix test's capture), ground truth known
  capture-k     PCL's real consecutive captures k+1 onto k (k = 1..4): no ground truth;
                the reference is pipelines/paper-best.yaml's answer (held to loop
                consistency by tests/matrix), computed once and kept in WORK

A pair is recovered when the verdict is not `failed` and RRE < 2 deg and RTE < 5 cm
(bench/partial_overlap.py's bounds). A failed coarse alignment falls back to the
identity, and on the consecutive captures (a few degrees and 11-21 cm apart) ICP
alone often converges from there: such a pose is right but not the pipeline's
recovery (its verdict is `failed`); the count "pose" says how many poses were
within the bounds whatever the verdict. Prints one row per pipeline and pair (key
points, RANSAC inliers, verdict, RRE, RTE) and the counts per pipeline.

Usage: tests/matrix/paper_pairs.py REGLAB WORK [PIPELINE...]   (from the repository root;
default: every pipelines/paper/*.yaml). PAIRS=REGEX keeps the pairs whose name matches.
Results are cached in WORK/results-<tag>.json with TAG=... (environment, default "run"),
so an interrupted run resumes and two builds can be compared with the same pairs.
"""
import glob
import json
import os
import re
import subprocess
import sys

import numpy as np

REGLAB, WORK = sys.argv[1], sys.argv[2]
PIPELINES = sys.argv[3:] or sorted(glob.glob("pipelines/paper/*.yaml"))
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "data")
sys.path.insert(0, os.path.join(ROOT, "bench"))
import moved_scan  # noqa: E402  (bench/partial_overlap.py's moved copies)
MAX_RRE, MAX_RTE = 2.0, 0.05
TAG = os.environ.get("TAG", "run")


def moved_copy(path, name):
    """bench/partial_overlap.py's moved copy (bench/moved_scan.py: 40 deg about z, then
    1.5 m along x, the sensor pose moved with the scan)."""
    T = moved_scan.rotation_z_then_x(40, 1.5)
    out = os.path.join(WORK, name + "_moved.pcd")
    truth = os.path.join(WORK, name + "_truth.txt")
    if not os.path.exists(out):
        moved_scan.moved_copy(path, out, T)
        np.savetxt(truth, T)
    return out, truth


def run(pipeline, src, tgt, truth=None):
    args = [REGLAB, "-q", "run", pipeline, "--source", src, "--target", tgt, "--json"]
    if truth:
        args += ["--truth", truth]
    p = subprocess.run(args, capture_output=True, text=True)
    try:
        return json.loads(p.stdout)
    except json.JSONDecodeError:
        return {"error": (p.stderr.strip() or "exit %d" % p.returncode)[-300:]}


def rre_rte(T, G):
    D = np.linalg.inv(np.asarray(G)) @ np.asarray(T)
    c = np.clip((np.trace(D[:3, :3]) - 1) / 2, -1, 1)
    return float(np.degrees(np.arccos(c))), float(np.linalg.norm(D[:3, 3]))


def pairs():
    out = []
    for path, name in ((os.path.join(DATA, "open3d/fragment.pcd"), "fragment"),
                       (os.path.join(DATA, "mosd/learn0.pcd"), "mosd-learn0"),
                       (os.path.join(DATA, "mosd/learn17.pcd"), "mosd-learn17"),
                       (os.path.join(DATA, "mosd/learn33.pcd"), "mosd-learn33"),
                       (os.path.join(DATA, "pcl-pairwise/capture0001.pcd"), "capture0001")):
        moved, truth = moved_copy(path, name)
        out.append(("moved-" + name, path, moved, truth))
    cap = lambda k: os.path.join(DATA, f"pcl-pairwise/capture000{k}.pcd")
    for k in range(1, 5):
        ref = os.path.join(WORK, f"capture-{k}-reference.txt")
        if not os.path.exists(ref):
            r = run(os.path.join(ROOT, "pipelines/paper-best.yaml"), cap(k + 1), cap(k))
            np.savetxt(ref, np.asarray(r["T_target_source"]))
        out.append((f"capture-{k + 1}->{k}", cap(k + 1), cap(k), ref))
    keep = os.environ.get("PAIRS")
    return [p for p in out if not keep or re.search(keep, p[0])]


def main():
    os.makedirs(WORK, exist_ok=True)
    cache_file = os.path.join(WORK, f"results-{TAG}.json")
    cache = json.load(open(cache_file)) if os.path.exists(cache_file) else {}
    todo = pairs()
    recovered = {}
    print(f"{'pipeline':42s} {'pair':20s} {'keypoints':>11s} {'inl':>4s} {'verdict':8s} {'RRE_deg':>8s} {'RTE_m':>7s} ok")
    for pipeline in PIPELINES:
        name = os.path.splitext(os.path.basename(pipeline))[0]
        for pair, src, tgt, truth in todo:
            key = name + " " + pair
            if key not in cache:
                cache[key] = run(pipeline, src, tgt, truth)
                json.dump(cache, open(cache_file, "w"), indent=1)
            r = cache[key]
            if "error" in r:
                print(f"{name:42s} {pair:20s} error: {r['error']}")
                recovered.setdefault(name, []).append((False, False))
                continue
            rre, rte = rre_rte(r["T_target_source"], np.loadtxt(truth))
            pose = rre < MAX_RRE and rte < MAX_RTE
            ok = pose and r["verdict"] != "failed"
            recovered.setdefault(name, []).append((ok, pose))
            kp = f"{r['source_keypoints']}/{r['target_keypoints']}"
            why = "" if r["converged"] else " " + r.get("reason", "")[:90]
            inl = str(r.get("coarse_inliers", "-"))
            mark = "yes" if ok else ("NO (pose ok)" if pose else "NO")
            print(f"{name:42s} {pair:20s} {kp:>11s} {inl:>4s} {r['verdict']:8s} {rre:8.2f} {rte:7.3f} {mark}{why}",
                  flush=True)
    print()
    for name, oks in recovered.items():
        print(f"{name:42s} recovered {sum(o for o, _ in oks)}/{len(oks)}  (pose within bounds {sum(p for _, p in oks)})")


if __name__ == "__main__":
    main()
