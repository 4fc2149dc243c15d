"""A real scan moved as a rigid whole, for the benchmarks' and the matrix tools'
moved copies: points, normals and the sensor pose. The PCD's VIEWPOINT of the copy
is T times the original's, so the normals filter orients the copy's normals
towards the moved sensor, as on a scan taken from there. A copy that kept the
original's VIEWPOINT (the origin) had normals flipped where the origin lies behind
the moved surfaces: SHOT, whose histograms take the normals' signs, then failed
the mOSD copies moved 40 degrees and 1.5 m with every detector (3-4 RANSAC
inliers; 13-49 with the moved VIEWPOINT; a copy rotated about the sensor alone
passed; tests/matrix/paper_pairs.py, issue 22)."""
import numpy as np
import open3d as o3d


def rotation_z_then_x(deg, tx):
    """T: a rotation of `deg` degrees about z, then a translation of `tx` m along x."""
    a = np.radians(deg)
    T = np.eye(4)
    T[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
    T[0, 3] = tx
    return T


def viewpoint(path):
    """A PCD header's VIEWPOINT (tx ty tz qw qx qy qz) as a 4x4 matrix (the identity
    without one, or for a file that is not a PCD)."""
    if not path.endswith(".pcd"):
        return np.eye(4)
    with open(path, "rb") as f:
        for line in f:
            words = line.split()
            if words and words[0] == b"VIEWPOINT":
                t, (w, x, y, z) = np.array(words[1:4], float), np.array(words[4:8], float)
                V = np.eye(4)
                V[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                             [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                             [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
                V[:3, 3] = t
                return V
            if words and words[0] == b"DATA":
                break
    return np.eye(4)


def quaternion(R):
    """(w, x, y, z) of a rotation matrix."""
    w = np.sqrt(max(0.0, 1 + np.trace(R))) / 2
    if w > 1e-6:
        return [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    i = int(np.argmax(np.diag(R)))  # a half turn: the axis from the diagonal
    j, k = (i + 1) % 3, (i + 2) % 3
    v = np.sqrt(max(0.0, 1 + R[i, i] - R[j, j] - R[k, k])) / 2
    q = [(R[k, j] - R[j, k]) / (4 * v), 0, 0, 0]
    q[1 + i], q[1 + j], q[1 + k] = v, (R[j, i] + R[i, j]) / (4 * v), (R[k, i] + R[i, k]) / (4 * v)
    return q


def with_viewpoint(path, V):
    """Rewrites the VIEWPOINT line of the PCD header at `path` to the pose V (the
    data after the header is copied as it is)."""
    data = open(path, "rb").read()
    start = data.index(b"VIEWPOINT")
    end = data.index(b"\n", start)
    line = "VIEWPOINT " + " ".join(f"{x:.9g}" for x in list(V[:3, 3]) + list(quaternion(V[:3, :3])))
    open(path, "wb").write(data[:start] + line.encode() + data[end:])


def moved_copy(path, out, T):
    """Writes the cloud at `path` moved by T (4x4) to the PCD `out`, its sensor pose
    moved with it."""
    pc = o3d.io.read_point_cloud(path)
    pc.transform(T)
    o3d.io.write_point_cloud(out, pc, write_ascii=False)
    with_viewpoint(out, T @ viewpoint(path))
