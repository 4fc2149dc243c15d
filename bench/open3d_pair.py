#!/usr/bin/python3
"""Open3D's reference global registration (its tutorial pipeline) on one pair:
voxel down-sampling, normals, FPFH on every point, RANSAC on feature matches,
point-to-plane ICP. Prints one JSON object: seconds (excluding file I/O) and the
errors against the ground truth.  Usage: open3d_pair.py SOURCE TARGET TRUTH VOXEL"""
import json
import sys
import time

import numpy as np
import open3d as o3d

src_path, tgt_path, truth_path, voxel = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
truth = np.loadtxt(truth_path)
src = o3d.io.read_point_cloud(src_path, remove_nan_points=True, remove_infinite_points=True)
tgt = o3d.io.read_point_cloud(tgt_path, remove_nan_points=True, remove_infinite_points=True)
reg = o3d.pipelines.registration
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
    s, t, sf, tf, True, dist, reg.TransformationEstimationPointToPoint(False), 3,
    [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(dist)],
    reg.RANSACConvergenceCriteria(100000, 0.999))
t2 = time.perf_counter()
fine = reg.registration_icp(s, t, 0.4 * voxel * 3, coarse.transformation, reg.TransformationEstimationPointToPlane(),
                            reg.ICPConvergenceCriteria(max_iteration=50))
t3 = time.perf_counter()
T = fine.transformation
dR = truth[:3, :3].T @ T[:3, :3]
rre = float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
rte = float(np.linalg.norm(T[:3, 3] - truth[:3, 3]))
print(json.dumps({"seconds": t3 - t0, "features_s": t1 - t0, "ransac_s": t2 - t1, "icp_s": t3 - t2,
                  "points": [len(s.points), len(t.points)], "fitness": fine.fitness, "inlier_rmse": fine.inlier_rmse,
                  "rotation_error_deg": rre, "translation_error_m": rte}))
