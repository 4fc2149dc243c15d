"""Shared fixtures of the Python module's tests: the CLI, the repository's data,
small pairs. ctest sets REGLAB_CLI, REGLAB_SOURCE_DIR and PYTHONPATH."""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import reglab

SOURCE_DIR = pathlib.Path(os.environ.get("REGLAB_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
CLI = os.environ.get("REGLAB_CLI", str(SOURCE_DIR / "build" / "bin" / "reglab"))
DATA = SOURCE_DIR / "data"
PIPELINES = SOURCE_DIR / "pipelines"
CAPTURE1 = DATA / "pcl-pairwise" / "capture0001.pcd"
CAPTURE2 = DATA / "pcl-pairwise" / "capture0002.pcd"


def run_cli(*args, check=True):
    """Runs the reglab CLI; returns the CompletedProcess (text)."""
    p = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if check and p.returncode not in (0, 1):
        raise AssertionError(f"reglab {' '.join(map(str, args))} exited {p.returncode}: {p.stderr}")
    return p


def cli_json(*args):
    return json.loads(run_cli(*args, "--json").stdout)


def write_matrix(path, T):
    """A 4x4 matrix as the CLI reads it, with every digit of each double."""
    path.write_text("\n".join(" ".join(f"{v:.17g}" for v in row) for row in np.asarray(T)) + "\n")
    return path


def small_pair(n=1500, seed=3):
    """A small real pair with partial overlap: two random subsets of a Kinect capture
    (1 cm apart in sampling), the second moved by a known small motion."""
    cloud = reglab.read_cloud(CAPTURE1).remove_non_finite()
    pts = cloud.points
    rng = np.random.default_rng(seed)
    a = np.ascontiguousarray(pts[rng.choice(len(pts), n, replace=False)], dtype=np.float64)
    b = np.ascontiguousarray(pts[rng.choice(len(pts), n, replace=False)], dtype=np.float64)
    c, s = np.cos(np.radians(2.0)), np.sin(np.radians(2.0))
    T = np.array([[c, -s, 0, 0.02], [s, c, 0, -0.01], [0, 0, 1, 0.005], [0, 0, 0, 1]])
    b = np.ascontiguousarray(b @ T[:3, :3].T + T[:3, 3])
    return a, b, T


@pytest.fixture(scope="session")
def icp_pipeline():
    """Refine-only point-to-point ICP, no preprocessing: fast, for many registrations."""
    return reglab.Pipeline({"reglab": 1, "name": "icp-only",
                            "refiner": {"icp_point_to_point": {"max_correspondence_distance": "5cm",
                                                               "max_iterations": 30}}})
