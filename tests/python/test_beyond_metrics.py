"""The metrics bench/beyond.py prints (bench/beyond_metrics.py) on hand-computed
cases, and its ATE against core's trajectory_metrics on a short sequence."""
import math
import sys

import numpy as np
import pytest

import reglab
from conftest import SOURCE_DIR

sys.path.insert(0, str(SOURCE_DIR / "bench"))
import beyond_metrics as bm  # noqa: E402


def pose(deg, axis, t):
    """Rotation of `deg` about `axis` (Rodrigues), then translation t."""
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    th = math.radians(deg)
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K
    T[:3, 3] = t
    return T


def test_rre_rte_hand_computed():
    G = pose(90, (0, 0, 1), (1, 2, 3))
    # 30 degrees more about x (in the frame of G), 0.3 / 0.4 m off: RRE 30, RTE 0.5
    T = G @ pose(30, (1, 0, 0), (0, 0, 0))
    T[:3, 3] = G[:3, 3] + (0.3, 0.4, 0)
    rre, rte = bm.rre_rte(T, G)
    assert rre == pytest.approx(30, abs=1e-9)
    assert rte == pytest.approx(0.5, abs=1e-12)
    assert bm.rre_rte(G, G) == pytest.approx((0, 0), abs=1e-6)
    assert bm.recovered(T, G, 31, 0.6)
    assert not bm.recovered(T, G, 29, 0.6)
    assert not bm.recovered(T, G, 31, 0.4)
    assert not bm.recovered(None, G, 31, 0.6)


def test_pose_matrix_hand_computed():
    # 90 degrees about z: q = (0, 0, sin 45, cos 45)
    s = math.sqrt(0.5)
    T = bm.pose_matrix(f"12.5 1 2 3 0 0 {s!r} {s!r}")
    np.testing.assert_allclose(T, pose(90, (0, 0, 1), (1, 2, 3)), atol=1e-12)


def test_chain_hand_computed():
    step = pose(90, (0, 0, 1), (1, 0, 0))  # 1 m forward along the frame's x, then a quarter turn
    P = bm.chain([step, step])
    assert len(P) == 3
    np.testing.assert_allclose(P[1][:3, 3], (1, 0, 0), atol=1e-12)
    np.testing.assert_allclose(P[2][:3, 3], (1, 1, 0), atol=1e-12)  # the second step along the turned x = world y
    np.testing.assert_allclose(P[2][:3, :3], pose(180, (0, 0, 1), (0, 0, 0))[:3, :3], atol=1e-12)


def test_ate_hand_computed():
    gt = [pose(0, (0, 0, 1), (k, 0, 0)) for k in range(3)]
    # errors 0, 0.3, 0.4 m: ATE sqrt((0.09 + 0.16) / 3)
    est = [pose(0, (0, 0, 1), t) for t in ((0, 0, 0), (1, 0.3, 0), (2, 0, 0.4))]
    assert bm.translation_errors(est, gt) == pytest.approx([0, 0.3, 0.4], abs=1e-12)
    assert bm.ate_rmse(est, gt) == pytest.approx(math.sqrt(0.25 / 3), abs=1e-12)
    # an estimate in another world frame is aligned on the first pose: no error
    X = pose(37, (0.2, 1, 0.3), (5, -2, 1))
    assert bm.ate_rmse([X @ g for g in gt], gt) == pytest.approx(0, abs=1e-12)
    with pytest.raises(ValueError):
        bm.ate_rmse(est[:2], gt)


def test_ratio_and_summary():
    assert bm.ratio(1.0, 4.0) == 0.25
    assert math.isnan(bm.ratio(1.0, 0.0))
    assert math.isnan(bm.ratio(None, 1.0))
    s = bm.summarise([(True, 0.1, 0.002, 1.0), (False, 9.0, 0.5, 2.0), (True, 0.3, 0.004, 0.5)])
    assert s == {"recovered": 2, "pairs": 3, "rre_deg": pytest.approx(0.2), "rte_m": pytest.approx(0.003),
                 "seconds": 3.5}
    assert math.isnan(bm.summarise([(False, 1, 1, 1)])["rte_m"])


def test_ate_equals_core_trajectory_metrics():
    """The bench's ATE of reglab's own odometry is core's (metrics.json) to rounding."""
    frames = reglab.simulate(views=36, max_frames=4)
    pipeline = {"reglab": 1, "name": "p2plane", "preprocess": [{"voxel_grid": {"leaf": "5cm"}}, {"normals": {"radius": "3res"}}],
                "refiner": {"icp_point_to_plane": {"max_correspondence_distance": "3res", "max_iterations": 30}}}
    rec = reglab.reconstruct(pipeline, frames=frames, coarse=False, loop_closure=False)
    core = rec.metrics["odometry"]
    assert core["ate_rmse_m"] > 0
    assert bm.ate_rmse(list(rec.odometry), list(rec.truth)) == pytest.approx(core["ate_rmse_m"], rel=1e-9, abs=1e-12)
    assert bm.translation_errors(list(rec.odometry), list(rec.truth)) == pytest.approx(core["cumulative_error_m"],
                                                                                        rel=1e-9, abs=1e-12)


def test_anchor_and_compare_hand_computed():
    # pair a: the fast configuration misses, the slow one recovers: the slow one is the anchor;
    # pair b: neither recovers: the faster; pair c: ours did not run (left out)
    rec = {("a", "ours"): (True, 0.2, 0.002, 1.0), ("a", "fast"): (False, 5.0, 0.3, 0.5), ("a", "slow"): (True, 0.1, 0.004, 4.0),
           ("b", "ours"): (True, 0.4, 0.006, 1.0), ("b", "fast"): (False, 9.0, 0.5, 1.0), ("b", "slow"): (False, 8.0, 0.4, 3.0),
           ("c", "fast"): (True, 0.1, 0.001, 1.0)}
    assert bm.anchor({"fast": rec[("a", "fast")], "slow": rec[("a", "slow")]})[0] == "slow"
    assert bm.anchor({})[0] is None
    c = bm.compare(["a", "b", "c"], rec, "ours", ["fast", "slow"])
    assert c["pairs"] == 2
    assert c["anchors"] == {"a": "slow", "b": "fast"}
    assert c["ours"]["recovered"] == 2 and c["theirs"]["recovered"] == 1
    assert c["rre_ratio"] == pytest.approx(0.3 / 0.1)  # medians 0.3 (0.2, 0.4) vs 0.1
    assert c["rte_ratio"] == pytest.approx(0.004 / 0.004)
    assert c["time_ratio"] == pytest.approx(2.0 / 5.0)
