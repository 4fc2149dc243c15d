"""simulate() gives the CLI's frames with ground-truth poses as numpy;
reconstruct() gives the CLI's trajectory, from frames or from a data file."""
import json

import numpy as np
import pytest

import reglab
from conftest import PIPELINES, run_cli


def test_simulate_equals_the_cli(tmp_path):
    calls = []
    frames = reglab.simulate(views=3, seed=5, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)] and len(frames) == 3
    f = frames[1]
    assert f.cloud.is_organized and (f.cloud.width, f.cloud.height) == (512, 424)
    assert f.pose.shape == (4, 4) and np.allclose(f.pose[:3, :3] @ f.pose[:3, :3].T, np.eye(3), atol=1e-9)
    assert f.intrinsics["fx"] == pytest.approx(365.456) and f.cloud.has_colors
    assert run_cli("simulate", "--views", 3, "--seed", 5, "-o", tmp_path / "sim", "-q").returncode == 0
    clouds = sorted((tmp_path / "sim" / "cloud").glob("*.pcd"))
    assert len(clouds) == 3
    cli = reglab.read_cloud(clouds[1])
    assert np.array_equal(cli.points, f.cloud.points, equal_nan=True)
    assert np.array_equal(cli.colors, f.cloud.colors)
    exact = reglab.simulate(views=2, noise=False, tilt="-10deg")
    assert not np.array_equal(exact[0].cloud.points, frames[0].cloud.points, equal_nan=True)


def test_reconstruct_frames_data_and_cli_agree(tmp_path):
    pipeline = PIPELINES / "sequence" / "paper-best.yaml"
    data = PIPELINES / "sequence" / "room-pan36.yaml"
    frames = reglab.simulate(views=36, seed=1, max_frames=4)
    assert len(frames) == 4
    seen = []
    a = reglab.reconstruct(pipeline, frames=frames, loop_closure=False, progress=lambda k, msg: seen.append(k))
    b = reglab.reconstruct(reglab.Pipeline.from_yaml(pipeline), data=data, loop_closure=False, max_frames=4,
                           output=tmp_path / "py")
    assert a.poses.shape == (4, 4, 4) and a.truth.shape == (4, 4, 4) and seen
    assert np.array_equal(a.poses, b.poses) and a.failures == b.failures == 0
    assert a.metrics["odometry"]["ate_rmse_m"] < 0.05 and a.metrics["pose_graph"] is None
    assert len(a.model) > 1000 and a.views[1]["registered"]
    assert run_cli("reconstruct", pipeline, "--data", data, "--no-loop-closure", "--max-frames", 4,
                   "-o", tmp_path / "cli").returncode == 0
    def untimed(d):  # what a run computes, without how long it took
        return {k: v for k, v in d.items() if "seconds" not in k}

    cli = json.loads((tmp_path / "cli" / "poses.json").read_text())["views"]
    py = json.loads((tmp_path / "py" / "poses.json").read_text())["views"]
    assert [untimed(v) for v in cli] == [untimed(v) for v in py] and len(py) == 4
    assert np.array_equal(np.array([v["T_world_frame"] for v in py]), a.poses)
    assert json.loads((tmp_path / "cli" / "metrics.json").read_text())["odometry_metrics"] == \
        json.loads((tmp_path / "py" / "metrics.json").read_text())["odometry_metrics"]


def test_interrupt_stops_simulate_and_reconstruct():
    """Ctrl-C (KeyboardInterrupt) in a progress callback stops the C++ work at once."""
    calls = []

    def stop_at_2(done, total):
        calls.append(done)
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        reglab.simulate(views=200, progress=stop_at_2)  # 200 views would take minutes
    assert calls == [1, 2]
    frames = reglab.simulate(views=36, max_frames=3)
    pipeline = {"preprocess": [{"voxel_grid": {"leaf": "3cm"}}, {"normals": {"radius": "3res"}}],
                "refiner": {"icp_point_to_plane": {"max_correspondence_distance": "3res"}}}
    with pytest.raises(KeyboardInterrupt):
        reglab.reconstruct(pipeline, frames=frames, loop_closure=False,
                           progress=lambda k, msg: (_ for _ in ()).throw(KeyboardInterrupt()))
