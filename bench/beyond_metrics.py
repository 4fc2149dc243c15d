"""The numbers bench/beyond.py prints, in one place: rotation / translation error
of a pose against the truth, recovered or not, the ATE of a trajectory, a
trajectory chained from relative poses, TUM pose lines, ratios and the per-method summary.
tests/python/test_beyond_metrics.py checks each on hand-computed cases, and the
ATE against core's trajectory_metrics (reglab.reconstruct) on a short sequence.

Conventions: poses are 4x4 numpy arrays; T_target_source maps source
coordinates into the target's; a trajectory is a list of T_world_frame.
"""
import math
import statistics

import numpy as np

from open3d_pair import rre_rte  # noqa: F401  (the one copy: degrees, metres)


def pose_matrix(line):
    """T_world_frame of a TUM line 'timestamp tx ty tz qx qy qz qw'."""
    v = [float(x) for x in line.split()]
    x, y, z, w = v[4:8]
    T = np.eye(4)
    T[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    T[:3, 3] = v[1:4]
    return T


def recovered(T, G, max_rre_deg, max_rte_m):
    """True when T is within max_rre_deg degrees and max_rte_m metres of G."""
    if T is None or G is None:
        return False
    rre, rte = rre_rte(np.asarray(T), np.asarray(G))
    return rre < max_rre_deg and rte < max_rte_m


def chain(relatives, first=None):
    """T_world_frame of every frame from T_{k-1,k} (frame k in frame k-1's
    coordinates, i.e. T_target_source with target k-1), the first frame at
    `first` (default the identity)."""
    poses = [np.eye(4) if first is None else np.asarray(first, dtype=float)]
    for T in relatives:
        poses.append(poses[-1] @ np.asarray(T, dtype=float))
    return poses


def translation_errors(est, gt):
    """Per frame ||t(A est_k) - t(gt_k)|| with A = gt_0 est_0^-1: the estimate
    aligned on the first pose, as core's trajectory_metrics does (TUM's ATE
    for odometry that starts at a known pose)."""
    if len(est) == 0 or len(est) != len(gt):
        raise ValueError(f"one ground-truth pose per estimated pose ({len(est)} estimated, {len(gt)} ground truth)")
    A = np.asarray(gt[0]) @ np.linalg.inv(np.asarray(est[0]))
    return [float(np.linalg.norm((A @ np.asarray(e))[:3, 3] - np.asarray(g)[:3, 3])) for e, g in zip(est, gt)]


def ate_rmse(est, gt):
    """Absolute trajectory error (RMS of translation_errors), metres."""
    e = translation_errors(est, gt)
    return math.sqrt(sum(x * x for x in e) / len(e))


def ratio(ours, theirs):
    """ours / theirs; NaN when either is missing or theirs is not positive."""
    if ours is None or theirs is None or not (theirs > 0) or math.isnan(ours):
        return float("nan")
    return ours / theirs


def summarise(rows):
    """rows: (recovered?, rre_deg, rte_m, seconds), one per pair. Returns
    {recovered, pairs, rre_deg, rte_m, seconds}: how many recovered, the median
    RRE / RTE over the recovered pairs (NaN when none) and the total seconds."""
    good = [r for r in rows if r[0]]
    med = lambda xs: statistics.median(xs) if xs else float("nan")
    return {"recovered": len(good), "pairs": len(rows), "rre_deg": med([r[1] for r in good]),
            "rte_m": med([r[2] for r in good]), "seconds": sum(r[3] for r in rows)}


def anchor(records):
    """The Open3D configuration a pair is compared with: records = {config:
    (recovered?, rre_deg, rte_m, seconds)}; the fastest that recovers the pair,
    else the fastest of all. Returns (config, record), or (None, None)."""
    if not records:
        return None, None
    good = {c: r for c, r in records.items() if r[0]}
    pool = good or records
    c = min(pool, key=lambda k: pool[k][3])
    return c, pool[c]


def compare(pairs, records, ours, configs):
    """Ours against Open3D's same method on the pairs where both ran. records:
    {(pair, method): (recovered?, rre_deg, rte_m, seconds)}, absent when a method
    did not run on a pair; configs: the Open3D configurations of that method
    (the anchor per pair: anchor()). Returns {pairs, ours, theirs (summarise()),
    anchors {pair: config}, rre_ratio, rte_ratio, time_ratio} with ratios ours /
    Open3D of the median RRE / RTE over each side's recovered pairs and of the
    total time."""
    mine, theirs, anchors = [], [], {}
    for p in pairs:
        c, r = anchor({k: records[(p, k)] for k in configs if (p, k) in records})
        if c is None or (p, ours) not in records:
            continue
        anchors[p] = c
        mine.append(records[(p, ours)])
        theirs.append(r)
    a, b = summarise(mine), summarise(theirs)
    return {"pairs": len(mine), "ours": a, "theirs": b, "anchors": anchors, "rre_ratio": ratio(a["rre_deg"], b["rre_deg"]),
            "rte_ratio": ratio(a["rte_m"], b["rte_m"]), "time_ratio": ratio(a["seconds"], b["seconds"])}
