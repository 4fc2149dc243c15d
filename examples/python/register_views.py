#!/usr/bin/python3
"""Two neighbouring simulated Kinect V2 views of the built-in room, registered
with reglab and with Open3D's reference pipeline (its tutorial: voxel grid,
normals, FPFH, RANSAC on feature matches, point-to-plane ICP), side by side.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/register_views.py [PIPELINE.yaml]
"""
import sys
import time

import numpy as np

import reglab


def errors(T, truth):
    dR = truth[:3, :3].T @ T[:3, :3]
    angle = np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1)))
    return angle, np.linalg.norm(T[:3, 3] - truth[:3, 3])


def open3d_register(source, target, voxel=0.02):
    import open3d as o3d
    reg = o3d.pipelines.registration
    t0 = time.perf_counter()

    def prepare(cloud):
        down = cloud.to_open3d().voxel_down_sample(voxel)
        down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
        fpfh = reg.compute_fpfh_feature(down, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100))
        return down, fpfh

    (s, sf), (t, tf) = prepare(source), prepare(target)
    coarse = reg.registration_ransac_based_on_feature_matching(
        s, t, sf, tf, True, 1.5 * voxel, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(1.5 * voxel)],
        reg.RANSACConvergenceCriteria(100000, 0.999))
    fine = reg.registration_icp(s, t, 1.2 * voxel, coarse.transformation, reg.TransformationEstimationPointToPlane(),
                                reg.ICPConvergenceCriteria(max_iteration=50))
    return np.asarray(fine.transformation), fine.fitness, time.perf_counter() - t0


def main():
    # 24 views of a 360-degree pan: neighbours are 15 degrees apart, with partial overlap
    frames = reglab.simulate(views=24, seed=1, max_frames=2)
    source, target = frames[1], frames[0]
    truth = np.linalg.inv(target.pose) @ source.pose
    pipeline = reglab.Pipeline.from_yaml(sys.argv[1]) if len(sys.argv) > 1 else reglab.Pipeline.default()
    r = pipeline.register(source, target)  # the frames' poses give the truth
    T_o3d, fitness_o3d, seconds_o3d = open3d_register(source.cloud, target.cloud)
    rre, rte = errors(T_o3d, truth)
    print(f"pair: views 1 -> 0 of the room pan, {len(source.cloud)} pixels each")
    print(f"{'':10}{'rotation error':>16}{'translation error':>19}{'fitness':>9}{'seconds':>9}")
    print(f"{'reglab':10}{r.rotation_error_deg:>12.3f} deg{r.translation_error_m * 100:>16.2f} cm"
          f"{r.fitness:>9.3f}{r.timings['total']:>9.2f}   ({pipeline.name})")
    print(f"{'Open3D':10}{rre:>12.3f} deg{rte * 100:>16.2f} cm{fitness_o3d:>9.3f}{seconds_o3d:>9.2f}   (tutorial pipeline)")
    print("reglab stages:", ", ".join(f"{k} {v:.3f} s" for k, v in r.timings.items()))


if __name__ == "__main__":
    main()
