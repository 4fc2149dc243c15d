"""A registration through Python equals `reglab run` on the same inputs, bit for bit."""
import json

import numpy as np

import reglab
from conftest import CAPTURE1, CAPTURE2, PIPELINES, cli_json, run_cli, write_matrix

# what both report about the registration itself (names and timings differ by nature)
SAME = ["T_target_source", "fitness", "inlier_rmse", "verdict", "converged", "reason", "weak_motion",
        "degeneracy_ratio", "source_points", "target_points",
        "source_keypoints", "target_keypoints", "coarse_inliers", "refine_iterations", "rmse_per_iteration",
        "T_target_source_truth", "rotation_error_deg", "translation_error_m"]


def assert_same(cli, py):
    for key in SAME:
        assert (key in cli) == (key in py), key
        if key in cli:
            assert py[key] == cli[key], key  # exact: JSON keeps every bit of a double


def test_files_default_pipeline_bit_identical():
    cli = cli_json("run", "--source", CAPTURE1, "--target", CAPTURE2)
    r = reglab.Pipeline.default().register(reglab.read_cloud(CAPTURE1), reglab.read_cloud(CAPTURE2))
    assert_same(cli, r.as_dict())
    assert np.array_equal(r.T, np.array(cli["T_target_source"]))
    assert r.fitness == cli["fitness"] and r.converged == cli["converged"]
    assert list(r.timings)[-1] == "total" and set(r.timings) == set(cli["timings_s"])  # the CLI's JSON sorts keys


def test_yaml_pipeline_with_truth_bit_identical(tmp_path):
    pipeline = PIPELINES / "paper-best.yaml"
    truth = np.eye(4)
    truth[:3, 3] = [0.01, -0.02, 0.005]
    cli = cli_json("run", pipeline, "--source", CAPTURE2, "--target", CAPTURE1, "--truth",
                   write_matrix(tmp_path / "truth.txt", truth))
    r = reglab.Pipeline.from_yaml(pipeline).register(reglab.read_cloud(CAPTURE2), reglab.read_cloud(CAPTURE1),
                                                     truth=truth)
    assert_same(cli, r.as_dict())
    assert r.rotation_error_deg == cli["rotation_error_deg"]


def test_data_file_bit_identical(tmp_path):
    data = tmp_path / "data.yaml"
    data.write_text("reglab: 1\ndata:\n  source: {kinect2: {mode: simulate, views: 24, seed: 1}}\n"
                    "  frames: {source: 1, target: 0}\n")
    pipeline = PIPELINES / "paper-best.yaml"
    cli = cli_json("run", pipeline, "--data", data)
    source, target, truth = reglab.load_pair(data)
    assert source.pose is not None and target.pose is not None and truth is not None
    assert source.cloud.is_organized and source.intrinsics["width"] == 512
    r = reglab.Pipeline.from_yaml(pipeline).register(source, target)  # truth from the frames' poses
    assert_same(cli, r.as_dict())
    assert np.array_equal(r.truth, np.array(cli["T_target_source_truth"]))


def test_refine_only_init_bit_identical(tmp_path):
    pipeline = tmp_path / "icp.yaml"
    pipeline.write_text("reglab: 1\npreprocess:\n  - voxel_grid: {leaf: 2cm}\n  - normals: {radius: 3res}\n"
                        "refiner: {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 40}}\n")
    init = np.eye(4)
    c, s = np.cos(0.03), np.sin(0.03)
    init[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    init[:3, 3] = [0.013, 0.002, -0.004]
    cli = cli_json("run", pipeline, "--source", CAPTURE2, "--target", CAPTURE1, "--init",
                   write_matrix(tmp_path / "init.txt", init))
    r = reglab.Pipeline.from_yaml(pipeline).register(reglab.read_cloud(CAPTURE2), reglab.read_cloud(CAPTURE1),
                                                     init=init)
    assert_same(cli, r.as_dict())


def test_arrays_equal_clouds(tmp_path):
    """An (N, 3) array registers exactly as the cloud file holding the same floats."""
    cloud = reglab.read_cloud(CAPTURE1).remove_non_finite()
    pts = np.ascontiguousarray(cloud.points[::7])
    moved = reglab.Cloud(pts).transformed(np.array([[1, 0, 0, 0.03], [0, 1, 0, 0], [0, 0, 1, 0.01], [0, 0, 0, 1.0]]))
    reglab.write_cloud(tmp_path / "a.pcd", reglab.Cloud(pts))
    # the array holds points only: the file gets the same floats without the moved
    # sensor pose `transformed` carries (normals are oriented towards it)
    reglab.write_cloud(tmp_path / "b.pcd", reglab.Cloud(np.ascontiguousarray(moved.points)))
    pipeline = PIPELINES / "paper-best.yaml"
    cli = cli_json("run", pipeline, "--source", tmp_path / "a.pcd", "--target", tmp_path / "b.pcd")
    r = reglab.Pipeline.from_yaml(pipeline).register(pts, np.ascontiguousarray(moved.points))
    assert_same(cli, r.as_dict())


def test_plugins_equal_cli_json():
    assert reglab.plugins() == json.loads(run_cli("plugins", "--json").stdout)
    refiners = reglab.plugins(kind="refiner")
    assert refiners and all(p["kind"] == "refiner" for p in refiners)
    icp = next(p for p in refiners if p["name"] == "icp_point_to_plane")
    assert any(q["name"] == "max_iterations" and q["type"] == "int" for q in icp["params"])
