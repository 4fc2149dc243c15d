"""Cloud.points / normals / colors are views of the cloud's own buffer (the
array's data pointer is the points'); conversions in and out keep the values."""
import numpy as np

import reglab
from conftest import CAPTURE1

POINT_BYTES = 48  # pcl::PointXYZRGBNormal


def address(a):
    return a.__array_interface__["data"][0]


def test_views_share_the_cloud_buffer():
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(100, 3)).astype(np.float32)
    rgb = rng.integers(0, 256, size=(100, 3), dtype=np.uint8)
    nrm = rng.normal(size=(100, 3))
    c = reglab.Cloud(pts, colors=rgb, normals=nrm)
    p, n, col = c.points, c.normals, c.colors
    base = address(p)
    assert address(c.points) == base  # a view, not a fresh copy each time
    assert p.strides == (POINT_BYTES, 4) and n.strides == (POINT_BYTES, 4) and col.strides == (POINT_BYTES, -1)
    assert address(n) == base + 16 and address(col) == base + 34  # one buffer: x y z _ nx ny nz _ b g r a
    assert p.dtype == np.float32 and col.dtype == np.uint8 and p.base is not None
    assert np.array_equal(p, pts) and np.array_equal(col, rgb) and np.array_equal(n, nrm.astype(np.float32))
    p[3] = [7, 8, 9]  # writes reach the cloud
    col[4] = [1, 2, 3]
    assert np.array_equal(c.points[3], [7, 8, 9]) and np.array_equal(c.colors[4], [1, 2, 3])
    assert np.array_equal(c.copy().points[3], [7, 8, 9])


def test_view_keeps_the_cloud_alive():
    pts = reglab.Cloud(np.arange(30, dtype=np.float64).reshape(10, 3)).points
    import gc
    gc.collect()
    assert np.array_equal(pts[9], [27, 28, 29])


def test_frame_and_file_views(tmp_path):
    cloud = reglab.read_cloud(CAPTURE1)
    assert cloud.is_organized and (cloud.width, cloud.height) == (640, 480) and len(cloud) == 640 * 480
    assert not cloud.has_normals and np.isnan(cloud.normals).all()
    f = reglab.Frame(cloud, id="c1")
    assert address(f.cloud.points) == address(cloud.points)  # the frame shares the cloud
    finite = cloud.remove_non_finite()
    reglab.write_cloud(tmp_path / "c.ply", finite)
    back = reglab.read_cloud(tmp_path / "c.ply")
    assert np.array_equal(back.points, finite.points)


def test_open3d_round_trip():
    import open3d as o3d
    rng = np.random.default_rng(2)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(rng.normal(size=(50, 3))))
    pcd.colors = o3d.utility.Vector3dVector(rng.uniform(size=(50, 3)))
    pcd.normals = o3d.utility.Vector3dVector(rng.normal(size=(50, 3)))
    c = reglab.Cloud.from_open3d(pcd)
    assert np.array_equal(c.points, np.asarray(pcd.points).astype(np.float32))
    assert np.array_equal(c.colors, np.round(np.asarray(pcd.colors) * 255).astype(np.uint8))
    back = c.to_open3d()
    assert np.allclose(np.asarray(back.points), np.asarray(pcd.points), atol=1e-6)
    assert np.allclose(np.asarray(back.colors), np.asarray(pcd.colors), atol=0.5 / 255 + 1e-9)
    assert np.allclose(np.asarray(back.normals), np.asarray(pcd.normals), atol=1e-6)
    # an Open3D cloud is accepted where a cloud is
    r = reglab.Pipeline({"refiner": {"icp_point_to_point": {"max_iterations": 5}}}).register(pcd, c)
    assert r.converged and r.fitness == 1.0 and np.allclose(r.T, np.eye(4), atol=1e-6)
