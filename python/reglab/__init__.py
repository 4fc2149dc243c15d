"""reglab: coarse-to-dense registration of RGB-D point clouds, from Python.

The C++ core does the work (the same code as the ``reglab`` command, the same
results bit for bit); this package takes and gives numpy arrays::

    import numpy as np, reglab
    frames = reglab.simulate(views=12)                 # Kinect V2 views of a room
    pipeline = reglab.Pipeline.from_yaml("pipelines/paper-best.yaml")
    result = pipeline.register(frames[1], frames[0])   # truth from the poses
    print(result.T, result.fitness, result.rotation_error_deg)

Main entry points: Pipeline (from_yaml, a dict, default) and its register(),
Cloud / Frame (numpy views), read_cloud / write_cloud, plugins(), simulate(),
reconstruct(), study() and load_results(). Errors: InputError (a ValueError
with message, fix, file, line, column) and ReglabError (a RuntimeError).
The GIL is released while C++ works.
"""

from ._errors import InputError, ReglabError
from . import _reglab
from ._reglab import (
    Cloud,
    Frame,
    Pipeline,
    Reconstruction,
    Registration,
    __version__,
    load_pair,
    plugins,
    read_cloud,
    reconstruct,
    set_log_level,
    simulate,
    study,
    write_cloud,
)

__all__ = [
    "Cloud", "Frame", "InputError", "Pipeline", "Reconstruction", "ReglabError", "Registration", "RESULT_COLUMNS",
    "load_pair", "load_results", "plugins", "read_cloud", "reconstruct", "set_log_level", "simulate", "study",
    "write_cloud",
]

# the columns of results.csv, in its order (DESIGN section 6)
RESULT_COLUMNS = ["study", "cell", "dataset", "frame", "transform", "detector", "descriptor", "aligner", "refiner",
                  "parameter", "x", "metric", "value", "seconds", "experiment", "kind", "repeat", "verdict"]


def load_results(path, as_frame=None):
    """The tidy rows of a finished (or interrupted) study, as results.csv has them.

    path: the study's output folder (or its results.sqlite).
    as_frame: True -> a pandas DataFrame (pandas must be importable); False -> a
        list of dicts; None (default) -> a DataFrame when pandas is importable,
        else the list. Columns: RESULT_COLUMNS; x is None / NaN for scalar metrics.
    Rows of failed cells are not included (their reasons are in manifest.json).
    """
    rows = _reglab._result_rows(path)
    if as_frame is False:
        return rows
    try:
        import pandas
    except ImportError:
        if as_frame:
            raise
        return rows
    return pandas.DataFrame(rows, columns=RESULT_COLUMNS)


def _cloud_from_open3d(pcd):
    """A Cloud copied from an open3d.geometry.PointCloud (points, colours, normals)."""
    return Frame(pcd).cloud


def _cloud_to_open3d(self, drop_non_finite=True):
    """This cloud as an open3d.geometry.PointCloud (float64 copies; colours as 0-1).

    drop_non_finite: leave out NaN / infinite points (Open3D's search structures
    do not expect them); False keeps every point, in order.
    """
    import numpy as np
    import open3d as o3d

    points = np.asarray(self.points, dtype=np.float64)
    keep = np.isfinite(points).all(axis=1) if drop_non_finite else slice(None)
    vec = o3d.utility.Vector3dVector
    pcd = o3d.geometry.PointCloud(vec(np.ascontiguousarray(points[keep])))
    if self.has_colors:
        pcd.colors = vec(np.ascontiguousarray(self.colors[keep], dtype=np.float64) / 255.0)
    if self.has_normals:
        pcd.normals = vec(np.ascontiguousarray(self.normals[keep], dtype=np.float64))
    return pcd


Cloud.from_open3d = staticmethod(_cloud_from_open3d)
Cloud.to_open3d = _cloud_to_open3d

# help() and reprs name the public package, not the extension inside it
for _obj in (Cloud, Frame, Pipeline, Reconstruction, Registration, load_pair, plugins, read_cloud, reconstruct,
             set_log_level, simulate, study, write_cloud):
    _obj.__module__ = __name__
del _obj
