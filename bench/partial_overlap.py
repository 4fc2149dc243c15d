#!/usr/bin/python3
"""Partial-overlap benchmark: reglab pipelines against Open3D's tutorial pipeline,
pair by pair, in the same run.

Pairs (issue 8):
  room-k+d   simulated Kinect V2 views of the built-in room, d x 15 degrees apart
             (d = 1, 2, 3: about 75 / 50 / 30 % overlap), ground truth from the simulator
  frag-k+d   the same inside the real scanned mesh open3d/frag_115.ply
  capture-k  real consecutive PCL Kinect captures k -> k+1 (no ground truth: the
             reference is Open3D's answer, and the loop T_12 T_23 against T_13 is checked)
  moved-X    a real scan moved by 40 degrees about z and 1.5 m along x (fragment.pcd, mOSD)

A pair is recovered when RRE < 2 deg and RTE < 5 cm (against the ground truth, or
against Open3D's answer for the captures). Times exclude file I/O on both sides:
reglab's `timings_s.total` (wall time of Pipeline::run) and Open3D's compute time.
Each pair runs RUNS times interleaved; the median time is reported.

Usage: partial_overlap.py REGLAB RUNS PIPELINE... (run from the repository root)
PAIRS=REGEX (environment) keeps only the pairs whose name matches.
"""
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import open3d as o3d

REGLAB, RUNS, PIPELINES = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
DATA = os.environ.get("REGLAB_SHARED_DATA", "../shared/data")
MAX_RRE, MAX_RTE = 2.0, 0.05
VOXEL = 0.01  # Open3D's voxel: the pipelines' preprocess leaf
reg = o3d.pipelines.registration


def rre_rte(T, G):
    dR = G[:3, :3].T @ T[:3, :3]
    return (float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))),
            float(np.linalg.norm(T[:3, 3] - G[:3, 3])))


def open3d_register(src_path, tgt_path):
    """Open3D's tutorial global registration: FPFH on every point at the voxel,
    RANSAC 100000 iterations with mutual filter, point-to-plane ICP."""
    src = o3d.io.read_point_cloud(src_path, remove_nan_points=True, remove_infinite_points=True)
    tgt = o3d.io.read_point_cloud(tgt_path, remove_nan_points=True, remove_infinite_points=True)
    t0 = time.perf_counter()

    def prepare(pc):
        down = pc.voxel_down_sample(VOXEL)
        down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * VOXEL, max_nn=30))
        f = reg.compute_fpfh_feature(down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * VOXEL, max_nn=100))
        return down, f

    s, sf = prepare(src)
    t, tf = prepare(tgt)
    dist = 1.5 * VOXEL
    coarse = reg.registration_ransac_based_on_feature_matching(
        s, t, sf, tf, True, dist, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(dist)],
        reg.RANSACConvergenceCriteria(100000, 0.999))
    fine = reg.registration_icp(s, t, 1.2 * VOXEL, coarse.transformation, reg.TransformationEstimationPointToPlane(),
                                reg.ICPConvergenceCriteria(max_iteration=50))
    return np.asarray(fine.transformation), time.perf_counter() - t0, {}


def reglab_register(pipeline, src_path, tgt_path):
    p = subprocess.run([REGLAB, "-q", "run", pipeline, "--source", src_path, "--target", tgt_path, "--json"],
                       capture_output=True, text=True)
    if p.returncode not in (0, 1) or not p.stdout.strip():
        return None, float("nan"), {"error": p.stderr.strip()[:200]}
    r = json.loads(p.stdout)
    T = np.array(r["T_target_source"]).reshape(4, 4)
    stages = {k: v for k, v in r["timings_s"].items() if k != "total"}
    return T, r["timings_s"]["total"], stages


def pose_matrix(line):
    v = [float(x) for x in line.split()]
    t, q = np.array(v[1:4]), v[4:8]  # qx qy qz qw
    x, y, z, w = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def simulate(work, name, scene, views):
    out = os.path.join(work, name)
    args = [REGLAB, "-q", "simulate", "--views", str(views), "-o", out]
    if scene != "room":
        args += ["--scene", scene]
    subprocess.run(args, check=True, capture_output=True)
    poses = [pose_matrix(l) for l in open(os.path.join(out, "groundtruth.txt")) if l.strip() and l[0] != "#"]
    return out, poses


def moved_copy(work, path, name):
    a = np.radians(40)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T[0, 3] = 1.5
    pc = o3d.io.read_point_cloud(path)
    pc.transform(T)
    out = os.path.join(work, name + "_moved.pcd")
    o3d.io.write_point_cloud(out, pc, write_ascii=False)
    return out, T


def build_pairs(work):
    pairs = []  # (name, source, target, truth or None)
    for tag, scene, starts in (("room", "room", (0, 8)), ("frag", os.path.join(DATA, "open3d/frag_115.ply"), (8, 12))):
        folder, poses = simulate(work, tag, scene, 24)  # 15 degrees apart
        for k in starts:
            for d in (1, 2, 3):
                s, t = k + d, k  # register view k+d onto view k
                G = np.linalg.inv(poses[t]) @ poses[s]
                pairs.append((f"{tag}-{k}+{d} ({15 * d} deg)", f"{folder}/cloud/{s:06d}.pcd", f"{folder}/cloud/{t:06d}.pcd", G))
    cap = lambda k: os.path.join(DATA, f"pcl-pairwise/capture000{k}.pcd")
    for k in range(1, 5):
        pairs.append((f"capture-{k}->{k + 1}", cap(k + 1), cap(k), None))
    pairs.append(("capture-1->3 (loop)", cap(3), cap(1), None))
    for path, name in ((os.path.join(DATA, "open3d/fragment.pcd"), "fragment"),
                       (os.path.join(DATA, "mosd/learn0.pcd"), "mosd-learn0"),
                       (os.path.join(DATA, "mosd/learn17.pcd"), "mosd-learn17"),
                       (os.path.join(DATA, "mosd/learn33.pcd"), "mosd-learn33")):
        moved, T = moved_copy(work, path, name)
        pairs.append((f"moved-{name} (40 deg, 1.5 m)", path, moved, T))
    return pairs


def main():
    methods = ["open3d"] + PIPELINES
    with tempfile.TemporaryDirectory() as work:
        pairs = [p for p in build_pairs(work) if re.search(os.environ.get("PAIRS", ""), p[0])]
        results = {}  # (pair, method) -> (T, median time, stages)
        for name, src, tgt, _ in pairs:
            for m in methods:
                runs = []
                for _ in range(RUNS):
                    runs.append(open3d_register(src, tgt) if m == "open3d" else reglab_register(m, src, tgt))
                times = [r[1] for r in runs if r[0] is not None]
                results[(name, m)] = (runs[-1][0], statistics.median(times) if times else float("nan"), runs[-1][2])
            print(f"  done {name}", file=sys.stderr, flush=True)

    short = {m: os.path.splitext(os.path.basename(m))[0] for m in methods}
    print(f"partial-overlap benchmark: {len(pairs)} pairs, recovered = RRE < {MAX_RRE} deg and RTE < {100 * MAX_RTE:.0f} cm; "
          f"median of {RUNS} runs; seconds exclude file I/O")
    print(f"{'pair':34s}" + "".join(f" | {short[m][:22]:>22s} RRE/RTE/s" for m in methods))
    ok = {m: 0 for m in methods}
    total = {m: 0.0 for m in methods}
    stage_sum = {m: {} for m in PIPELINES}
    captures = {}
    for name, _, _, G in pairs:
        ref = G if G is not None else results[(name, "open3d")][0]
        row = f"{name:34s}"
        for m in methods:
            T, secs, stages = results[(name, m)]
            total[m] += secs
            for k, v in stages.items():
                if m in stage_sum:
                    stage_sum[m][k] = stage_sum[m].get(k, 0) + v
            if T is None:
                row += f" | {'error':>32s}"
                continue
            rre, rte = rre_rte(T, ref)
            good = rre < MAX_RRE and rte < MAX_RTE
            if m == "open3d" and G is None:
                good = True  # the reference of the captures
            ok[m] += good
            if name.startswith("capture"):
                captures[(name, m)] = T
            row += f" | {'ok ' if good else 'MISS'} {rre:6.2f} {100 * rte:6.2f}cm {secs:6.2f}"
        print(row)
    print(f"{'recovered':34s}" + "".join(f" | {ok[m]:>2d}/{len(pairs):<29d}" for m in methods))
    print(f"{'total seconds':34s}" + "".join(f" | {total[m]:32.2f}" for m in methods))
    print(f"{'time vs open3d':34s}" + "".join(f" | {total[m] / total['open3d']:32.2f}" for m in methods))
    print("captures without ground truth: open3d is the reference; loop consistency T_12 T_23 vs T_13 "
          "(capture k->k+1 maps k+1 into k):")
    for m in methods:
        try:
            T12, T23, T13 = (captures[(f"capture-{a}", m)] for a in ("1->2", "2->3", "1->3 (loop)"))
        except KeyError:
            continue
        rre, rte = rre_rte(T12 @ T23, T13)
        print(f"  {short[m]:24s} loop error {rre:.3f} deg, {100 * rte:.2f} cm")
    for m in PIPELINES:
        parts = ", ".join(f"{k} {v:.2f}" for k, v in stage_sum[m].items())
        print(f"where {short[m]}'s {total[m]:.2f} s go (sums over pairs; the two sides' stages overlap): {parts}")


if __name__ == "__main__":
    main()
