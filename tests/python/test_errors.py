"""Every error class the module raises, with its attributes: reglab.InputError
(a ValueError with message, fix, file, line, column), reglab.ReglabError (a
RuntimeError), TypeError / ValueError naming the argument; never a crash."""
import numpy as np
import pytest

import reglab
from conftest import CAPTURE1, small_pair


def test_input_error_from_a_file(tmp_path):
    missing = tmp_path / "nope.pcd"
    with pytest.raises(reglab.InputError) as e:
        reglab.read_cloud(missing)
    assert isinstance(e.value, ValueError)
    assert e.value.file == str(missing) and e.value.line is None and e.value.message == "no such file"
    assert e.value.fix and str(e.value) == f"{missing}: no such file\n  fix: {e.value.fix}"
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    with pytest.raises(reglab.InputError, match="the file is empty"):
        reglab.read_cloud(empty)


def test_input_error_from_yaml_has_line_and_column(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("reglab: 1\nrefiner:\n  icp_point_to_plane: {max_iterations: many}\n")
    with pytest.raises(reglab.InputError) as e:
        reglab.Pipeline.from_yaml(f)
    assert (e.value.file, e.value.line) == (str(f), 3) and e.value.column > 1
    assert "max_iterations" in e.value.message and e.value.fix
    assert str(e.value).startswith(f"{f}:3:{e.value.column}: ")


def test_init_errors(icp_pipeline):
    a, b, _ = small_pair(300)
    with pytest.raises(reglab.InputError) as e:
        icp_pipeline.register(a, b, init=np.diag([2.0, 1, 1, 1]))
    assert e.value.file == "init" and "not a rigid transform" in e.value.message
    with pytest.raises(reglab.InputError, match="init is ignored by this pipeline: its aligner 'ransac'") as e:
        reglab.Pipeline.default().register(a, b, init=np.eye(4))
    assert e.value.fix.startswith("drop init")
    with pytest.raises(ValueError, match=r"init: shape \(3, 3\) is not \(4, 4\)"):
        icp_pipeline.register(a, b, init=np.eye(3))
    with pytest.raises(TypeError, match="truth: expected a 4x4 matrix"):
        icp_pipeline.register(a, b, truth="identity")


@pytest.mark.parametrize("bad, error, words", [
    (np.zeros((10, 3), dtype=np.int64), TypeError, "source: dtype int64 is not supported"),
    ([[0.0, 0.0, 0.0]] * 10, TypeError, "source: expected a reglab.Cloud, a reglab.Frame"),
    (np.zeros((10, 4)), ValueError, r"source: shape \(10, 4\) is not \(N, 3\)"),
    (np.zeros(30), ValueError, r"source: shape \(30,\) is not \(N, 3\); reshape it"),
    (np.zeros((0, 3)), ValueError, "source: the array has no points"),
    (np.zeros((3, 10)).T, ValueError, "source: the array is not C-contiguous"),
    (np.zeros((10, 6))[:, :3], ValueError, "source: the array is not C-contiguous"),
    (np.full((10, 3), np.nan), ValueError, "source: no finite point"),
])
def test_bad_arrays_name_the_argument(icp_pipeline, bad, error, words):
    _, b, _ = small_pair(300)
    with pytest.raises(error, match=words):
        icp_pipeline.register(bad, b)


def test_bad_cloud_arguments():
    pts = np.zeros((5, 3))
    with pytest.raises(ValueError, match="colors: 4 rows, but the points have 5"):
        reglab.Cloud(pts, colors=np.zeros((4, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match=r"colors: row 2 holds 2\.5.*float colours are in \[0, 1\]"):
        c = np.zeros((5, 3))
        c[2, 1] = 2.5
        reglab.Cloud(pts, colors=c)
    with pytest.raises(TypeError, match="normals: dtype uint8 is not supported"):
        reglab.Cloud(pts, normals=np.zeros((5, 3), dtype=np.uint8))
    with pytest.raises(TypeError, match="path: expected a path"):
        reglab.read_cloud(42)


def test_argument_errors(icp_pipeline, tmp_path):
    a, b, _ = small_pair(300)
    with pytest.raises(TypeError, match="threads: expected an int"):
        icp_pipeline.register(a, b, threads="2")
    with pytest.raises(ValueError, match=r"threads: -1 is outside \[0, 4096\]"):
        icp_pipeline.register(a, b, threads=-1)
    with pytest.raises(reglab.InputError) as e:
        reglab.plugins(plugin_paths=[tmp_path / "absent"])
    assert e.value.message == "plugin_paths: no such folder" and e.value.file == str(tmp_path / "absent")
    with pytest.raises(TypeError, match="plugin_paths: expected a list of folders"):
        reglab.plugins(plugin_paths=str(tmp_path))
    with pytest.raises(reglab.InputError, match="unknown plugin kind 'refinr'"):
        reglab.plugins(kind="refinr")
    with pytest.raises(ValueError, match="odometry: 'sideways' is not one of"):
        reglab.reconstruct(icp_pipeline, frames=[a, b], odometry="sideways")
    with pytest.raises(ValueError, match="give the views as frames"):
        reglab.reconstruct(icp_pipeline)
    with pytest.raises(reglab.InputError, match="voxel must be metric"):
        reglab.reconstruct(icp_pipeline, frames=[a, b], voxel="3res")
    with pytest.raises(ValueError, match="shard: 1/1 is not a slice"):
        reglab.study(tmp_path / "s.yaml", tmp_path / "out", shard="1/1")
    with pytest.raises(reglab.InputError, match="unknown kinect2|unknown parameter|did you mean"):
        reglab.simulate(views=2, tilts="5deg")
    with pytest.raises(reglab.InputError) as e:
        reglab.load_results(tmp_path)
    assert e.value.message == f"no results.sqlite in '{tmp_path}'"


def test_reglab_error_is_a_runtime_error(tmp_path):
    cloud = reglab.read_cloud(CAPTURE1)
    with pytest.raises(reglab.ReglabError, match="could not create a file in") as e:
        reglab.write_cloud(tmp_path / "no" / "such" / "folder" / "x.ply", cloud)
    assert isinstance(e.value, RuntimeError)
