#!/usr/bin/python3
"""Open3D's reference global registration (its tutorial pipeline): voxel
down-sampling, normals (radius 2 voxels), FPFH (radius 5 voxels) on every point,
RANSAC (100000 iterations, confidence 0.999) on feature matches, point-to-plane
ICP (1.2 voxels). The one copy of that pipeline the benchmarks use: bench/pair.sh
runs this file, bench/partial_overlap.py imports it.

CONFIGURATIONS are the settings an Open3D user would try, fastest first: the
tutorial's voxel sizes (5, 3, 2 cm) each with and without RANSAC's mutual filter
(in Open3D 0.16 the mutual filter is the slower path). FALLBACK (1 cm, mutual
filter) is run only when none of those recovers a pair (issue 20: the anchor is
the fastest configuration that recovers the pair, never a slow path).

Usage: open3d_pair.py SOURCE TARGET TRUTH VOXEL   prints one JSON object: seconds
(excluding file I/O), per-stage seconds and the errors against the ground truth."""
import json
import sys
import time

import numpy as np
import open3d as o3d

reg = o3d.pipelines.registration


def rre_rte(T, G):
    """Rotation error (degrees) and translation error (metres) of T against G."""
    dR = G[:3, :3].T @ T[:3, :3]
    return (float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))),
            float(np.linalg.norm(T[:3, 3] - G[:3, 3])))


CONFIGURATIONS = [(0.05, False), (0.05, True), (0.03, False), (0.03, True), (0.02, False), (0.02, True)]
FALLBACK = (0.01, True)


def config_name(config):
    voxel, mutual = config
    return f"{100 * voxel:g}cm{'+mutual' if mutual else ''}"


def read(path):
    return o3d.io.read_point_cloud(path, remove_nan_points=True, remove_infinite_points=True)


def register(src_path, tgt_path, voxel, mutual=True):
    """Registers SOURCE onto TARGET; returns (T 4x4, seconds without file I/O, info)."""
    return register_clouds(read(src_path), read(tgt_path), voxel, mutual)


def register_clouds(src, tgt, voxel, mutual=True):
    """As register(), on clouds already read."""
    t0 = time.perf_counter()

    def prepare(pc):
        down = pc.voxel_down_sample(voxel)
        down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
        fpfh = reg.compute_fpfh_feature(down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))
        return down, fpfh

    s, sf = prepare(src)
    t, tf = prepare(tgt)
    t1 = time.perf_counter()
    dist = 1.5 * voxel
    coarse = reg.registration_ransac_based_on_feature_matching(
        s, t, sf, tf, mutual, dist, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(dist)],
        reg.RANSACConvergenceCriteria(100000, 0.999))
    t2 = time.perf_counter()
    fine = reg.registration_icp(s, t, 1.2 * voxel, coarse.transformation, reg.TransformationEstimationPointToPlane(),
                                reg.ICPConvergenceCriteria(max_iteration=50))
    t3 = time.perf_counter()
    info = {"features_s": t1 - t0, "ransac_s": t2 - t1, "icp_s": t3 - t2, "points": [len(s.points), len(t.points)],
            "fitness": fine.fitness, "inlier_rmse": fine.inlier_rmse}
    return np.asarray(fine.transformation), t3 - t0, info


if __name__ == "__main__":
    src_path, tgt_path, truth_path, voxel = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    # bench/pair.sh: the tutorial's setting with the mutual filter, at the given voxel
    T, seconds, info = register(src_path, tgt_path, voxel)
    rre, rte = rre_rte(T, np.loadtxt(truth_path))
    print(json.dumps({"seconds": seconds, **info, "rotation_error_deg": rre, "translation_error_m": rte}))
