"""bench/moved_scan.py, the moved copies of the benchmarks and tests/matrix: the
copy's points are T times the original's and its VIEWPOINT is T times the
original's pose, for a 40-degree turn with a 1.5 m shift and for a half turn
(the quaternion's other branch)."""
import sys

import numpy as np
import open3d as o3d

from conftest import DATA, SOURCE_DIR

sys.path.insert(0, str(SOURCE_DIR / "bench"))
import moved_scan  # noqa: E402


def test_viewpoint_and_points_move_with_the_scan(tmp_path):
    src = DATA / "mosd" / "learn17.pcd"
    V0 = moved_scan.viewpoint(str(src))
    half = np.eye(4)
    half[:3, :3] = np.diag([-1.0, 1.0, -1.0])  # a half turn about y
    half[:3, 3] = [0.2, -0.1, 0.3]
    for T in (moved_scan.rotation_z_then_x(40, 1.5), half):
        out = str(tmp_path / "moved.pcd")
        moved_scan.moved_copy(str(src), out, T)
        np.testing.assert_allclose(moved_scan.viewpoint(out), T @ V0, atol=1e-7)
        a = np.asarray(o3d.io.read_point_cloud(str(src)).points)
        b = np.asarray(o3d.io.read_point_cloud(out).points)
        np.testing.assert_allclose(b, a @ T[:3, :3].T + T[:3, 3], atol=1e-5)  # float32 in the file


def test_rotation_z_then_x():
    T = moved_scan.rotation_z_then_x(90, 1.5)
    np.testing.assert_allclose(T @ [1, 0, 0, 1], [1.5, 1, 0, 1], atol=1e-12)
