#!/usr/bin/python3
"""Global aligners side by side (issue 19, section 2): reglab's fgr, gnc_tls and
ransac against Open3D 0.16's registration_fgr_based_on_feature_matching and
registration_ransac_based_on_feature_matching, on the same pairs, in one run.

Pairs: bench/partial_overlap.py's (its pair generation is imported, not copied):
simulated room views 15/30/45 degrees apart, real consecutive PCL captures and
real scans moved by 40 degrees and 1.5 m (fragment, mOSD learn0/17/33). PAIRS=REGEX
keeps the pairs whose name matches (default: all but the frag_115 views).

Both sides see the same kind of input: pipelines/accurate.yaml's coarse stages
(1 cm voxel grid, normals at 3res, a 2 cm copy, key points on a 5 cm grid, FPFH at
5res of the 2 cm copy). reglab computes its own with `reglab run` on each
aligner's pipeline without its refiner (pipelines/accurate.yaml for ransac,
pipelines/beyond/fgr.yaml, pipelines/beyond/gnc_tls.yaml); Open3D computes FPFH
on its 2 cm copy and keeps the columns of the points nearest a 5 cm voxel grid's.
Lengths are the same multiples of each side's measured 2 cm resolution: FGR's
maximum_correspondence_distance (use_absolute_scale) and RANSAC's distance 2.5res.
Open3D's RANSAC: 3 points, edge-length checker 0.9 and distance checker,
RANSACConvergenceCriteria(100000, 0.999), timed with mutual_filter False and
True; its anchor per pair is the faster of the two that recovers (the faster of
both when neither does: beyond_metrics.anchor).

Time: the aligner alone (reglab's `timings_s.align`; Open3D's call), features
excluded on both sides. Success: every coarse answer is refined the same way
(Open3D's point-to-plane ICP on the 1 cm clouds, 3 x their resolution, 50
iterations) and counts when the refined pose is within 2 deg / 5 cm of the truth
(the captures have none: the reference is the refined answer that fits best,
Open3D's fitness at 2 cm, as partial_overlap.py). RRE/RTE are the coarse answer's.
`verdict wrong` counts reglab answers reported converged that did not recover.

Usage: bench/beyond_aligners.py REGLAB   (from the repository root; WORK=DIR keeps
the generated pairs). Prints one row per pair and method, then the summary."""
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

REGLAB = sys.argv[1]
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.argv = [sys.argv[0], REGLAB, "1"]  # partial_overlap reads REGLAB RUNS from its arguments at import
import partial_overlap as po  # noqa: E402
import beyond_metrics as bm  # noqa: E402
from open3d_pair import rre_rte  # noqa: E402

reg = o3d.pipelines.registration
o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
OURS = {"fgr": "pipelines/beyond/fgr.yaml", "gnc_tls": "pipelines/beyond/gnc_tls.yaml", "ransac": "pipelines/accurate.yaml"}
O3D = ["o3d_fgr", "o3d_ransac", "o3d_ransac_mutual"]
FEATURES = {}  # path -> (1 cm cloud with normals, key point cloud, key point FPFH, 2 cm resolution)


def coarse_pipeline(work, name, path):
    """The pipeline without its refiner: the aligner's answer is the result."""
    out = os.path.join(work, f"coarse_{name}.yaml")
    with open(os.path.join(ROOT, path)) as f:
        lines = [l for l in f if not l.startswith("refiner:")]
    with open(out, "w") as f:
        f.writelines(lines)
    return out


def ours(pipeline, src, tgt):
    p = subprocess.run([REGLAB, "-q", "run", pipeline, "--source", src, "--target", tgt, "--json"],
                       capture_output=True, text=True)
    if p.returncode not in (0, 1) or not p.stdout.strip():
        raise RuntimeError(f"{pipeline} {src} -> {tgt}: exit {p.returncode}: {p.stderr.strip()[:300]}")
    r = json.loads(p.stdout)
    return np.array(r["T_target_source"]).reshape(4, 4), r["timings_s"]["align"], r["converged"], r.get("reason", "")


def features(path):
    if path in FEATURES:
        return FEATURES[path]
    pc = o3d.io.read_point_cloud(path, remove_nan_points=True, remove_infinite_points=True)
    fine = pc.voxel_down_sample(0.01)
    res1 = float(np.mean(fine.compute_nearest_neighbor_distance()))
    fine.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * res1, max_nn=30))
    coarse = fine.voxel_down_sample(0.02)
    res = float(np.mean(coarse.compute_nearest_neighbor_distance()))
    grid = coarse.voxel_down_sample(0.05)
    tree = o3d.geometry.KDTreeFlann(coarse)
    idx = np.unique([tree.search_knn_vector_3d(p, 1)[1][0] for p in np.asarray(grid.points)])
    fpfh = reg.compute_fpfh_feature(coarse, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * res, max_nn=100))
    kf = reg.Feature()
    kf.data = np.asarray(fpfh.data)[:, idx]
    keys = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(coarse.points)[idx]))
    FEATURES[path] = (fine, res1, keys, kf, res)
    return FEATURES[path]


def open3d_methods(src, tgt):
    fs, _, ks, sf, res_s = features(src)
    ft, _, kt, tf, res_t = features(tgt)
    d = 2.5 * 0.5 * (res_s + res_t)
    out = {}
    t0 = time.perf_counter()
    r = reg.registration_fgr_based_on_feature_matching(
        ks, kt, sf, tf, reg.FastGlobalRegistrationOption(maximum_correspondence_distance=d, use_absolute_scale=True,
                                                         iteration_number=64, tuple_scale=0.95, maximum_tuple_count=1000))
    out["o3d_fgr"] = (np.asarray(r.transformation), time.perf_counter() - t0)
    for name, mutual in (("o3d_ransac", False), ("o3d_ransac_mutual", True)):
        t0 = time.perf_counter()
        r = reg.registration_ransac_based_on_feature_matching(
            ks, kt, sf, tf, mutual, d, reg.TransformationEstimationPointToPoint(False), 3,
            [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(d)],
            reg.RANSACConvergenceCriteria(100000, 0.999))
        out[name] = (np.asarray(r.transformation), time.perf_counter() - t0)
    return out


def refine(src, tgt, T):
    fs, res_s, *_ = features(src)
    ft, res_t, *_ = features(tgt)
    r = reg.registration_icp(fs, ft, 3 * 0.5 * (res_s + res_t), T, reg.TransformationEstimationPointToPlane(),
                             reg.ICPConvergenceCriteria(max_iteration=50))
    return np.asarray(r.transformation), r.fitness


def run(work=None):
    """Every method on every pair: (pairs, rows [(pair, method, success, rre, rte,
    seconds, verdict)], with a row per pair for o3d_ransac_anchor, the faster of
    Open3D's two RANSAC configurations that recovers the pair (beyond_metrics.anchor))."""
    work = work or os.environ.get("WORK") or tempfile.mkdtemp(prefix="beyond_aligners_")
    os.makedirs(work, exist_ok=True)
    keep = re.compile(os.environ.get("PAIRS", r"^(room|capture|moved)"))
    pairs = [p for p in po.build_pairs(work) if keep.search(p[0])]
    coarse = {m: coarse_pipeline(work, m, path) for m, path in OURS.items()}
    methods = list(OURS) + O3D
    rows = []  # (pair, method, success, rre, rte, seconds, verdict)
    print(f"{'pair':34} {'method':18} {'ok':>3} {'RRE deg':>8} {'RTE m':>8} {'align s':>8}  verdict")
    for name, src, tgt, truth in pairs:
        answers = {}
        for m in OURS:
            T, s, conv, why = ours(coarse[m], src, tgt)
            answers[m] = (T, s, "converged" if conv else "not converged: " + why[:60])
        for m, (T, s) in open3d_methods(src, tgt).items():
            answers[m] = (T, s, "")
        refined = {m: refine(src, tgt, a[0]) for m, a in answers.items()}
        reference = truth if truth is not None else refined[max(refined, key=lambda m: refined[m][1])][0]
        for m in methods:
            T, s, verdict = answers[m]
            ok = bm.recovered(refined[m][0], reference, po.MAX_RRE, po.MAX_RTE)
            rre, rte = rre_rte(T, reference)
            rows.append((name, m, ok, rre, rte, s, verdict))
            print(f"{name:34} {m:18} {'yes' if ok else 'no':>3} {rre:8.3f} {rte:8.4f} {s:8.3f}  {verdict}", flush=True)
    by = {(r[0], r[1]): r for r in rows}
    for name, *_ in pairs:
        c, _ = bm.anchor({m: by[(name, m)][2:6] for m in ("o3d_ransac", "o3d_ransac_mutual")})
        rows.append((name, "o3d_ransac_anchor") + by[(name, c)][2:6] + (c,))
    return pairs, rows


def records(rows):
    """{(pair, method): (success, rre, rte, seconds)} of run()'s rows."""
    return {(r[0], r[1]): tuple(r[2:6]) for r in rows}


def main():
    pairs, rows = run()
    summary(rows, pairs, list(OURS) + O3D + ["o3d_ransac_anchor"])


def summary(rows, pairs, methods):
    n = len(pairs)
    print(f"\n{len(pairs)} pairs. Per method: recovered, median coarse RRE/RTE over the recovered pairs, align time "
          "(median and sum over all pairs), reglab answers reported converged that are wrong")
    print(f"{'method':18} {'recovered':>9} {'RRE deg':>8} {'RTE m':>8} {'median s':>9} {'sum s':>8} {'verdict wrong':>13}")
    stats = {}
    for m in methods:
        rs = [r for r in rows if r[1] == m]
        st = stats[m] = bm.summarise([r[2:6] for r in rs])
        wrong = sum(1 for r in rs if not r[2] and r[6] == "converged")
        wr = str(wrong) if m in OURS else "-"
        med = statistics.median([r[5] for r in rs]) if rs else float("nan")
        print(f"{m:18} {st['recovered']:>5}/{n:<3} {st['rre_deg']:8.3f} {st['rte_m']:8.4f} {med:9.3f} "
              f"{st['seconds']:8.2f} {wr:>13}")
    print("\nGoals:")
    for ours_m, theirs in (("fgr", "o3d_fgr"), ("ransac", "o3d_ransac_anchor")):
        so, st = stats[ours_m], stats[theirs]
        ratio = bm.ratio(so["seconds"], st["seconds"])
        met = so["recovered"] >= st["recovered"] and ratio <= 0.5
        print(f"  {ours_m} vs {theirs}: success {so['recovered']} vs {st['recovered']}, time {ratio:.2f}x (sum) -> "
              f"{'met' if met else 'NOT met'}")
    print("  gnc_tls: Open3D 0.16 has no GNC-TLS registration; compared with the others in the table only")
    f, r = stats["fgr"], stats["ransac"]
    speed = bm.ratio(r["seconds"], f["seconds"])
    print(f"  fgr {speed:.1f}x faster than ours ransac (sum), success {f['recovered']} vs {r['recovered']} -> "
          f"{'met' if speed >= 5 and f['recovered'] >= r['recovered'] else 'NOT met'}")
    return stats


if __name__ == "__main__":
    main()
