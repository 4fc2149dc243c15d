#pragma once
// The pieces of the `reglab` Python module (pybind11): conversions between numpy
// and reglab's types, the plugin registries, and one bind_* per area. Every
// conversion checks its argument and names it in the TypeError / ValueError;
// reglab's own errors become reglab.InputError / reglab.ReglabError (module.cpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "reglab/engine/pipeline.hpp"
#include "reglab/registry.hpp"
#include "reglab/types.hpp"

namespace reglab::python {

namespace py = pybind11;

// ---- clouds and frames ------------------------------------------------------

// A cloud from an (N, 3) float32/float64 C-contiguous array of points, optional
// colours (N, 3) uint8 or float in [0, 1], optional normals (N, 3) float. Missing
// normals are NaN and missing colour black, as load_cloud() reads them. `name`
// is the argument's name in error messages ("source", "points").
Cloud::Ptr cloud_from_arrays(py::handle points, py::handle colors, py::handle normals, const std::string& name);
// An open3d.geometry.PointCloud (duck-typed, Open3D is never imported here), or nullptr.
Cloud::Ptr cloud_from_open3d(py::handle object, const std::string& name);
// What register() and reconstruct() accept for one view: a reglab.Frame, a
// reglab.Cloud, an (N, 3) array or an Open3D point cloud. TypeError otherwise.
Frame frame_from_object(py::handle object, const std::string& name);

// ---- matrices ---------------------------------------------------------------

// A 4x4 rigid transform from anything numpy reads as one (TypeError / ValueError
// naming `name`), checked and re-orthonormalised like a transform file
// (to_isometry: a non-rigid matrix is an InputError at `name`).
Eigen::Isometry3d isometry_from_object(py::handle object, const std::string& name);
py::array_t<double> to_numpy(const Eigen::Isometry3d& T);
py::array_t<double> to_numpy(const Eigen::MatrixXd& m);

// ---- arguments --------------------------------------------------------------

// A thread budget argument: None -> 0 (the process budget), else an int in [0, 4096].
int thread_argument(py::handle threads);
// A list of folders (str or os.PathLike), each an existing directory (the CLI's
// --plugin-path check, InputError naming it), or empty for None.
std::vector<std::string> path_list(py::handle paths, const std::string& name);
// str or os.PathLike -> str; TypeError naming `name` otherwise.
std::string path_argument(py::handle path, const std::string& name);

// The plugin registry of the default folders (REGLAB_PLUGIN_PATH, the build tree
// or the install prefix beside libreglab) with `extra` searched first. Scanned
// once per set of folders and value of REGLAB_PLUGIN_PATH, then shared.
std::shared_ptr<const Registry> registry_for(const std::vector<std::string>& extra);

// reglab.Pipeline: the spec, the plugin objects and the registry they came from.
struct PyPipeline {
  std::shared_ptr<Registry> registry;  // the shared one, plus folders the file added
  PipelineSpec spec;
  std::shared_ptr<const Pipeline> pipeline;
};
// A reglab.Pipeline, a YAML file's path or a dict (TypeError otherwise).
PyPipeline pipeline_argument(py::handle pipeline, py::handle plugin_paths);

// Runs Python's signal handlers (Ctrl-C) from C++ work the GIL was released for:
// takes the GIL, and when a handler raised, keeps that exception and returns true.
// The caller stops its work and calls rethrow() once it holds the GIL again.
class Interruption {
 public:
  bool check();  // called without the GIL
  // With the GIL: a callback's exception to re-raise later (also makes check() true).
  void keep(py::error_already_set&& e);
  bool raised() const { return pending_.has_value(); }
  void rethrow();  // with the GIL: re-raises the kept exception, if any

 private:
  std::optional<py::error_already_set> pending_;
};

// ---- the areas ----------------------------------------------------------------

void bind_errors(py::module_& m);
void bind_clouds(py::module_& m);
void bind_pipelines(py::module_& m);
void bind_sequences(py::module_& m);
void bind_studies(py::module_& m);

}  // namespace reglab::python
