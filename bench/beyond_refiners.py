#!/usr/bin/python3
"""The refiners beyond the paper against Open3D 0.16's own, in one run (issue 19.4):
our icp_point_to_plane, gicp and colored_icp against Open3D's registration_icp
(point-to-plane), registration_generalized_icp and registration_colored_icp, on
the same clouds, from the same start, with the same maximum correspondence
distance (3 cm) and iteration cap (50).

Pairs:
  room-k+d   simulated Kinect V2 views of the built-in room (`reglab simulate`, 24
             views, the pairs of bench/partial_overlap.py), d x 15 degrees apart
  frag-k+d   the same inside the real scanned, coloured mesh open3d/frag_115.ply
  crop-X     a real coloured scan (open3d/fragment.pcd, mOSD learn0/17/33) cut into
             two overlapping parts (x below its 70th percentile, x above its 30th),
             the source part moved by 10 degrees about (0.3, 1, 0.2) and 10 cm:
             real geometry and real colour with a known motion
  capture-k  the real consecutive PCL Kinect captures k+1 -> k (XYZ only: coloured
             ICP does not run on them; no ground truth: the reference is the answer,
             of all methods', with the highest Open3D fitness at 1 cm)
Every cloud is preprocessed once, by Open3D (1 cm voxel grid, normals within 3 cm,
at most 30 neighbours, towards the camera), and written as PCD: both sides read
the same points, colours and normals. The start is the truth moved by 1.5 degrees
and (2, -1.5, 1) cm (the identity for the captures). A pair is recovered when
RRE < 0.5 deg and RTE < 1 cm. Times: our `timings_s.refine` (the refiner alone,
covariances and colour gradients included) and Open3D's call, both median of RUNS.

Robust kernels (huber, tukey, cauchy, geman_mcclure; Open3D 0.16 has no
Welsch): our icp_point_to_plane with `robust_kernel` and kernel_scale 2 cm
beside Open3D's registration_icp with TransformationEstimationPointToPlane(
HuberLoss / TukeyLoss / CauchyLoss (k = 2 cm) / GMLoss (k = (2 cm)^2: Open3D's
Geman-McClure weight is k / (k + r^2)^2, ours (s^2 / (s^2 + r^2))^2, the same up
to a constant factor when k = s^2)). Coloured ICP has two Open3D
configurations (one scale, the tutorial's three); each pair's anchor is the
faster one that recovers it (beyond_metrics.anchor).

Usage: beyond_refiners.py REGLAB [RUNS]   (from the repository root;
REFINER_PAIRS=REGEX keeps the pairs whose name matches)
As a module: run(reglab, runs, work) -> (pairs, records, iterations, failures);
report(*that) prints the per-pair table and the summary, and returns the
comparisons (beyond_metrics.compare per method) and the times per iteration.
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

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import beyond_metrics as bm  # noqa: E402
from beyond_metrics import pose_matrix, rre_rte  # noqa: E402

reg = o3d.pipelines.registration
REGLAB = None  # set by run()
DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
VOXEL, DIST, ITERS, KERNEL = 0.01, 0.03, 50, 0.02
MAX_RRE, MAX_RTE = 0.5, 0.01
KERNELS = ("huber", "tukey", "cauchy", "geman_mcclure")
OURS = {  # name -> (plugin, its own parameters)
    "icp_point_to_plane": ("icp_point_to_plane", {}),
    "gicp": ("gicp", {}),
    "colored_icp s1": ("colored_icp", {"scales": 1}),
    "colored_icp s3": ("colored_icp", {"scales": 3}),
    **{f"p2plane {k}": ("icp_point_to_plane", {"robust_kernel": k, "kernel_scale": f"{100 * KERNEL:g}cm"}) for k in KERNELS},
}
# each of ours -> Open3D's configurations of the same method (the anchor per pair: the fastest that recovers it)
FAMILY = {"icp_point_to_plane": ["o3d point-to-plane"], "gicp": ["o3d gicp"],
          "colored_icp s1": ["o3d colored", "o3d colored 3 scales"],
          "colored_icp s3": ["o3d colored", "o3d colored 3 scales"],
          **{f"p2plane {k}": [f"o3d point-to-plane {k}"] for k in KERNELS}}
OPEN3D = list(dict.fromkeys(c for cs in FAMILY.values() for c in cs))
COLOURED = {"colored_icp s1", "colored_icp s3", "o3d colored", "o3d colored 3 scales"}


def o3d_kernel(name):
    return {"huber": lambda: reg.HuberLoss(KERNEL), "tukey": lambda: reg.TukeyLoss(KERNEL),
            "cauchy": lambda: reg.CauchyLoss(KERNEL), "geman_mcclure": lambda: reg.GMLoss(KERNEL * KERNEL)}[name]()


def make_transform(deg, axis, t):
    T = np.eye(4)
    T[:3, :3] = o3d.geometry.get_rotation_matrix_from_axis_angle(np.radians(deg) * np.asarray(axis) / np.linalg.norm(axis))
    T[:3, 3] = t
    return T


def preprocess(pc, path):
    d = pc.voxel_down_sample(VOXEL)
    d.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * VOXEL, max_nn=30))
    d.orient_normals_towards_camera_location(np.zeros(3))
    o3d.io.write_point_cloud(path, d)
    return path


def read(path):
    return o3d.io.read_point_cloud(path, remove_nan_points=True, remove_infinite_points=True)


def build_pairs(work):
    pairs = []  # (name, source file, target file, truth or None)
    for tag, scene in (("room", None), ("frag", os.path.join(DATA, "open3d/frag_115.ply"))):
        out = os.path.join(work, tag)
        args = [REGLAB, "-q", "simulate", "--views", "24", "-o", out] + (["--scene", scene] if scene else [])
        subprocess.run(args, check=True, capture_output=True)
        poses = [pose_matrix(l) for l in open(os.path.join(out, "groundtruth.txt")) if l.strip() and l[0] != "#"]
        for k in ((0, 8) if tag == "room" else (8, 12)):
            for d in (1, 2, 3):
                s, t = k + d, k
                f = lambda i: preprocess(read(f"{out}/cloud/{i:06d}.pcd"), f"{out}/v{i}.pcd")
                pairs.append((f"{tag}-{k}+{d} ({15 * d} deg)", f(s), f(t), np.linalg.inv(poses[t]) @ poses[s]))
    G = make_transform(10, (0.3, 1, 0.2), (0.1, 0, 0))
    for rel, name in (("open3d/fragment.pcd", "fragment"), ("mosd/learn0.pcd", "learn0"),
                      ("mosd/learn17.pcd", "learn17"), ("mosd/learn33.pcd", "learn33")):
        pc = read(os.path.join(DATA, rel))
        x = np.asarray(pc.points)[:, 0]
        lo, hi = np.percentile(x, 30), np.percentile(x, 70)
        src = pc.select_by_index(np.where(x < hi)[0])
        tgt = pc.select_by_index(np.where(x > lo)[0])
        src.transform(np.linalg.inv(G))  # source coordinates: T_target_source = G
        pairs.append((f"crop-{name}", preprocess(src, f"{work}/{name}_s.pcd"), preprocess(tgt, f"{work}/{name}_t.pcd"), G))
    cap = lambda k: preprocess(read(os.path.join(DATA, f"pcl-pairwise/capture000{k}.pcd")), f"{work}/capture{k}.pcd")
    for k in range(1, 5):
        pairs.append((f"capture-{k + 1}->{k}", cap(k + 1), cap(k), None))
    return pairs


def open3d_run(method, src, tgt, start):
    s, t = read(src), read(tgt)
    crit = reg.ICPConvergenceCriteria(relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=ITERS)
    t0 = time.perf_counter()
    if method == "o3d point-to-plane":
        r = reg.registration_icp(s, t, DIST, start, reg.TransformationEstimationPointToPlane(), crit)
    elif method.startswith("o3d point-to-plane "):
        kernel = o3d_kernel(method.split()[-1])
        t0 = time.perf_counter()  # the kernel object is not part of the registration
        r = reg.registration_icp(s, t, DIST, start, reg.TransformationEstimationPointToPlane(kernel), crit)
    elif method == "o3d gicp":
        r = reg.registration_generalized_icp(s, t, DIST, start, reg.TransformationEstimationForGeneralizedICP(), crit)
    elif method == "o3d colored":
        r = reg.registration_colored_icp(s, t, DIST, start, reg.TransformationEstimationForColoredICP(), crit)
    else:  # Open3D's tutorial schedule: voxel copies at 4 and 2 cm, then 1 cm; distances 3 leaves as ours
        T = start
        for leaf in (4 * VOXEL, 2 * VOXEL, VOXEL):
            a, b = (s, t) if leaf == VOXEL else (s.voxel_down_sample(leaf), t.voxel_down_sample(leaf))
            if leaf != VOXEL:
                for c in (a, b):
                    c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * leaf, max_nn=30))
            r = reg.registration_colored_icp(a, b, 3 * leaf, T, reg.TransformationEstimationForColoredICP(), crit)
            T = r.transformation
    return np.asarray(r.transformation), time.perf_counter() - t0, None


def ours_run(method, src, tgt, start, work):
    pipe = os.path.join(work, method.replace(" ", "_") + ".yaml")
    plugin, own = OURS[method]
    params = {**own, "max_correspondence_distance": DIST, "max_iterations": ITERS}
    open(pipe, "w").write("reglab: 1\nrefiner: {%s: {%s}}\n" % (plugin, ", ".join(f"{k}: {v}" for k, v in params.items())))
    init = os.path.join(work, "init.txt")
    np.savetxt(init, start)
    p = subprocess.run([REGLAB, "-q", "run", pipe, "--source", src, "--target", tgt, "--init", init, "--json"],
                       capture_output=True, text=True)
    if p.returncode not in (0, 1) or not p.stdout.strip():
        return None, float("nan"), p.stderr.strip().splitlines()[0] if p.stderr.strip() else f"exit {p.returncode}"
    r = json.loads(p.stdout)
    return np.array(r["T_target_source"]).reshape(4, 4), r["timings_s"]["refine"], r["refine_iterations"]


def run(reglab, runs=1, work=None):
    """Every method on every pair: (pairs [(name, src, tgt, truth)], records
    {(pair, method): (recovered?, rre_deg, rte_m, seconds)}, iterations
    {(pair, method): refine iterations of ours}, failures {(pair, method): reason})."""
    global REGLAB
    REGLAB = reglab
    methods = OPEN3D + list(OURS)
    own = tempfile.TemporaryDirectory() if work is None else None
    work = own.name if own else work
    os.makedirs(work, exist_ok=True)
    keep = re.compile(os.environ.get("REFINER_PAIRS", ""))
    pairs = [p for p in build_pairs(work) if keep.search(p[0])]
    res = {}
    for name, src, tgt, G in pairs:
        start = make_transform(1.5, (0.3, 1, 0.2), (0.02, -0.015, 0.01)) @ G if G is not None else np.eye(4)
        coloured = np.asarray(read(src).colors).size > 0
        for m in methods:
            if m in COLOURED and not coloured:
                res[(name, m)] = (None, float("nan"), "no colour")
                continue
            runs_ = [open3d_run(m, src, tgt, start) if m in OPEN3D else ours_run(m, src, tgt, start, work)
                     for _ in range(runs)]
            ok = [r for r in runs_ if r[0] is not None]
            res[(name, m)] = (runs_[-1][0], statistics.median(r[1] for r in ok) if ok else float("nan"), runs_[-1][2])
        if G is None:  # the captures: the best-fitting answer at 1 cm is the reference
            s, t = read(src), read(tgt)
            fit = {m: reg.evaluate_registration(s, t, VOXEL, res[(name, m)][0]).fitness
                   for m in methods if res[(name, m)][0] is not None}
            G = res[(name, max(fit, key=fit.get))][0]
        pairs[pairs.index(next(p for p in pairs if p[0] == name))] = (name, src, tgt, G)
        print(f"  refiners: done {name}", file=sys.stderr, flush=True)
    records, iterations, failures = {}, {}, {}
    for name, _, _, G in pairs:
        for m in methods:
            T, secs, extra = res[(name, m)]
            if T is None:
                failures[(name, m)] = str(extra)
                continue
            rre, rte = rre_rte(T, G)
            records[(name, m)] = (bm.recovered(T, G, MAX_RRE, MAX_RTE), rre, rte, secs)
            if isinstance(extra, int):
                iterations[(name, m)] = extra
    if own:
        own.cleanup()
    return pairs, records, iterations, failures


def report(pairs, records, iterations, failures):
    methods = OPEN3D + list(OURS)
    print(f"refiners beyond the paper vs Open3D 0.16: {len(pairs)} pairs, start 1.5 deg / 2.7 cm off the truth "
          f"(captures: identity), max correspondence distance {DIST} m, at most {ITERS} iterations, 1 cm voxels, "
          f"kernel scale {KERNEL} m; recovered = RRE < {MAX_RRE} deg and RTE < {100 * MAX_RTE:.0f} cm")
    print(f"{'pair':22s}" + "".join(f" | {m[:22]:>22s} RRE/RTEmm/s" for m in methods))
    for name, *_ in pairs:
        row = f"{name:22s}"
        for m in methods:
            if (name, m) not in records:
                row += f" | {failures.get((name, m), '-')[:33]:>33s}"
                continue
            good, rre, rte, secs = records[(name, m)]
            row += f" | {'ok ' if good else 'MISS'} {rre:6.2f} {1000 * rte:7.1f} {secs:6.2f}"
        print(row)
    names = [p[0] for p in pairs]
    print("ours against Open3D's same method (its fastest configuration that recovers each pair; pairs where both ran):")
    print(f"  {'ours':20s} {'pairs':>5s} | {'recovered':>9s} {'RRE deg':>8s} {'RTE mm':>7s} {'s':>7s} | "
          f"{'Open3D':>9s} {'RRE deg':>8s} {'RTE mm':>7s} {'s':>7s} | {'RRE x':>6s} {'RTE x':>6s} {'time x':>6s}")
    out = {}
    for m, configs in FAMILY.items():
        c = bm.compare(names, records, m, configs)
        out[m] = c
        a, b = c["ours"], c["theirs"]
        print(f"  {m:20s} {c['pairs']:5d} | {a['recovered']:>9d} {a['rre_deg']:8.3f} {1000 * a['rte_m']:7.2f} "
              f"{a['seconds']:7.2f} | {b['recovered']:>9d} {b['rre_deg']:8.3f} {1000 * b['rte_m']:7.2f} {b['seconds']:7.2f}"
              f" | {c['rre_ratio']:6.2f} {c['rte_ratio']:6.2f} {c['time_ratio']:6.2f}")
        used = sorted(set(c["anchors"].values()))
        if len(configs) > 1:
            print(f"  {'':20s} anchors: " + ", ".join(f"{u} on {sum(1 for v in c['anchors'].values() if v == u)}" for u in used))
    per_it = {}
    for m in ("icp_point_to_plane", "gicp", "colored_icp s1"):
        both = [n for n in names if (n, m) in iterations and (n, "icp_point_to_plane") in iterations]
        its = sum(iterations[(n, m)] for n in both)
        secs = sum(records[(n, m)][3] for n in both)
        per_it[m] = secs / its if its else float("nan")
        print(f"  {m:20s} {1000 * per_it[m]:.2f} ms per iteration over {its} iterations ({len(both)} pairs; "
              f"the refine stage over its iterations, setup included)")
    print(f"  gicp / point-to-plane refine time per iteration, setup included: "
          f"{bm.ratio(per_it['gicp'], per_it['icp_point_to_plane']):.2f}x (the goal's ratio per iteration, the "
          f"covariances taken out: build/bin/reglab_bench_icp --benchmark_filter=net_)")
    real = [n for n in names if n.startswith("crop-")]
    for m in ("colored_icp s1", "colored_icp s3", "icp_point_to_plane", "o3d colored", "o3d point-to-plane"):
        rtes = [1000 * records[(n, m)][2] for n in real if (n, m) in records]
        if rtes:
            print(f"  real coloured pairs (crop-*), {m:20s} mean RTE {statistics.mean(rtes):.2f} mm: "
                  + ", ".join(f"{v:.2f}" for v in rtes))
    return out, per_it


def main():
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    report(*run(sys.argv[1], runs))


if __name__ == "__main__":
    main()
