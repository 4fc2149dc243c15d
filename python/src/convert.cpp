// numpy <-> reglab conversions, argument checks and the shared registries.
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>

#include "bindings.hpp"
#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"

namespace fs = std::filesystem;

namespace reglab::python {

using namespace pybind11::literals;

namespace {

std::string type_name(py::handle object) { return py::str(py::type::handle_of(object).attr("__name__")); }

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

enum class Want { Float, FloatOrUint8 };

// The array behind `object` after every check a (N, 3) argument gets; `rows`
// (when >= 0) is the N it must have.
py::array checked_n3(py::handle object, const std::string& name, Want want, py::ssize_t rows) {
  if (!py::isinstance<py::array>(object))
    throw py::type_error(name + ": expected a numpy array of shape (N, 3), got " + type_name(object) +
                         " (convert it with np.asarray(" + name + ", dtype=np.float64))");
  auto a = py::reinterpret_borrow<py::array>(object);
  const char kind = a.dtype().kind();
  const bool is_float = kind == 'f' && (a.itemsize() == 4 || a.itemsize() == 8);
  const bool is_u8 = kind == 'u' && a.itemsize() == 1;
  if (!is_float && !(want == Want::FloatOrUint8 && is_u8))
    throw py::type_error(name + ": dtype " + std::string(py::str(a.dtype())) + " is not supported; give " +
                         (want == Want::Float ? "float32 or float64" : "uint8 (0-255) or float32/float64 (0-1)") +
                         " (e.g. " + name + ".astype(np.float64))");
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw py::value_error(name + ": shape " + shape_text(a) + " is not (N, 3)" +
                          (a.ndim() == 1 && a.shape(0) % 3 == 0 ? "; reshape it with " + name + ".reshape(-1, 3)"
                                                                : ""));
  if (rows >= 0 && a.shape(0) != rows)
    throw py::value_error(name + ": " + std::to_string(a.shape(0)) + " rows, but the points have " +
                          std::to_string(rows) + "; give one row per point");
  if (a.shape(0) == 0) throw py::value_error(name + ": the array has no points; give at least one row");
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(name + ": the array is not C-contiguous (a slice, a transpose or a view with strides); "
                                 "pass np.ascontiguousarray(" +
                          name + ")");
  return a;
}

// Row i, column j of a checked float array, as float.
template <class T>
float at(const py::array& a, py::ssize_t i, int j) {
  return static_cast<float>(static_cast<const T*>(a.data())[i * 3 + j]);
}

float float_at(const py::array& a, py::ssize_t i, int j) {
  return a.itemsize() == 4 ? at<float>(a, i, j) : at<double>(a, i, j);
}

void copy_colors(const py::array& c, const std::string& name, Cloud& cloud) {
  const auto n = static_cast<py::ssize_t>(cloud.size());
  if (c.dtype().kind() == 'u') {
    const auto* rgb = static_cast<const std::uint8_t*>(c.data());
    for (py::ssize_t i = 0; i < n; ++i) {
      Point& p = cloud[static_cast<size_t>(i)];
      p.r = rgb[3 * i], p.g = rgb[3 * i + 1], p.b = rgb[3 * i + 2];
    }
    return;
  }
  for (py::ssize_t i = 0; i < n; ++i) {
    std::uint8_t v[3];
    for (int j = 0; j < 3; ++j) {
      const float f = float_at(c, i, j);
      if (!(f >= 0.0f && f <= 1.0f))
        throw py::value_error(name + ": row " + std::to_string(i) + " holds " + std::to_string(f) +
                              "; float colours are in [0, 1] (uint8 colours in 0-255)");
      v[j] = static_cast<std::uint8_t>(std::lround(f * 255.0f));
    }
    Point& p = cloud[static_cast<size_t>(i)];
    p.r = v[0], p.g = v[1], p.b = v[2];
  }
}

}  // namespace

Cloud::Ptr cloud_from_arrays(py::handle points, py::handle colors, py::handle normals, const std::string& name) {
  const py::array pts = checked_n3(points, name, Want::Float, -1);
  const py::ssize_t n = pts.shape(0);
  // (a default py::array is an empty array, not a null handle: optional says "not given")
  std::optional<py::array> col, nor;
  if (!colors.is_none()) col = checked_n3(colors, name == "points" ? "colors" : name + ".colors", Want::FloatOrUint8, n);
  if (!normals.is_none()) nor = checked_n3(normals, name == "points" ? "normals" : name + ".normals", Want::Float, n);
  auto cloud = std::make_shared<Cloud>();
  cloud->resize(static_cast<size_t>(n));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  size_t finite = 0;
  for (py::ssize_t i = 0; i < n; ++i) {
    Point& p = (*cloud)[static_cast<size_t>(i)];
    p.x = float_at(pts, i, 0), p.y = float_at(pts, i, 1), p.z = float_at(pts, i, 2);
    p.data[3] = 1.0f;
    if (nor) {
      p.normal_x = float_at(*nor, i, 0), p.normal_y = float_at(*nor, i, 1), p.normal_z = float_at(*nor, i, 2);
      p.data_n[3] = 0.0f;
      p.curvature = 0.0f;
    } else {
      p.normal_x = p.normal_y = p.normal_z = p.curvature = nan;
    }
    p.r = p.g = p.b = 0, p.a = 255;
    finite += is_finite(p);
  }
  if (finite == 0)
    throw py::value_error(name + ": no finite point (all NaN or infinite); give a cloud with valid points");
  if (col) copy_colors(*col, name == "points" ? "colors" : name + ".colors", *cloud);
  cloud->width = static_cast<std::uint32_t>(n);
  cloud->height = 1;
  cloud->is_dense = finite == static_cast<size_t>(n);
  return cloud;
}

Cloud::Ptr cloud_from_open3d(py::handle object, const std::string& name) {
  const py::handle type = py::type::handle_of(object);
  const std::string module = py::str(type.attr("__module__"));
  if (module.rfind("open3d", 0) != 0 || !py::hasattr(object, "points")) return nullptr;
  const py::module_ np = py::module_::import("numpy");
  auto array = [&](const char* attr) {
    return np.attr("ascontiguousarray")(np.attr("asarray")(object.attr(attr)), "dtype"_a = np.attr("float64"));
  };
  if (py::len(object.attr("points")) == 0) throw py::value_error(name + ": the Open3D point cloud has no points");
  const py::object colors = object.attr("has_colors")().cast<bool>() ? array("colors") : py::none();
  const py::object normals = object.attr("has_normals")().cast<bool>() ? array("normals") : py::none();
  return cloud_from_arrays(array("points"), colors, normals, name);
}

Frame frame_from_object(py::handle object, const std::string& name) {
  if (py::isinstance<Frame>(object)) return object.cast<Frame>();
  Frame f;
  f.id = name;
  if (py::isinstance<Cloud>(object)) {
    f.cloud = object.cast<Cloud::Ptr>();
  } else if (py::isinstance<py::array>(object)) {
    f.cloud = cloud_from_arrays(object, py::none(), py::none(), name);
  } else if (Cloud::Ptr c = cloud_from_open3d(object, name)) {
    f.cloud = c;
  } else {
    throw py::type_error(name + ": expected a reglab.Cloud, a reglab.Frame, an (N, 3) numpy array or an "
                                "open3d.geometry.PointCloud, got " +
                         type_name(object));
  }
  return f;
}

Eigen::Isometry3d isometry_from_object(py::handle object, const std::string& name) {
  // null when numpy cannot read it as float64 (ensure() clears the error)
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(object);
  if (!a) throw py::type_error(name + ": expected a 4x4 matrix of numbers, got " + type_name(object));
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw py::value_error(name + ": shape " + shape_text(a) + " is not (4, 4); give a 4x4 rigid transform");
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = a.at(r, c);
  return to_isometry(m, name);
}

py::array_t<double> to_numpy(const Eigen::Isometry3d& T) { return to_numpy(Eigen::MatrixXd(T.matrix())); }

py::array_t<double> to_numpy(const Eigen::MatrixXd& m) {
  py::array_t<double> a({m.rows(), m.cols()});
  auto v = a.mutable_unchecked<2>();
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) v(r, c) = m(r, c);
  return a;
}

int thread_argument(py::handle threads) {
  if (threads.is_none()) return 0;
  if (py::isinstance<py::bool_>(threads) || !py::isinstance<py::int_>(threads))
    throw py::type_error("threads: expected an int (0 = every core of the process budget), got " +
                         type_name(threads));
  const long long n = threads.cast<long long>();
  if (n < 0 || n > 4096) throw py::value_error("threads: " + std::to_string(n) + " is outside [0, 4096]");
  return static_cast<int>(n);
}

std::string path_argument(py::handle path, const std::string& name) {
  if (py::isinstance<py::str>(path)) return path.cast<std::string>();
  const py::module_ os = py::module_::import("os");
  if (py::isinstance(path, os.attr("PathLike"))) return py::str(os.attr("fspath")(path));
  throw py::type_error(name + ": expected a path (str or os.PathLike), got " + type_name(path));
}

std::vector<std::string> path_list(py::handle paths, const std::string& name) {
  std::vector<std::string> out;
  if (paths.is_none()) return out;
  if (py::isinstance<py::str>(paths) || !py::isinstance<py::iterable>(paths))
    throw py::type_error(name + ": expected a list of folders, got " + type_name(paths) + " (write [" +
                         (py::isinstance<py::str>(paths) ? "'" + paths.cast<std::string>() + "'" : "...") + "])");
  for (py::handle p : paths) {
    const std::string dir = path_argument(p, name);
    std::error_code ec;
    if (!fs::exists(dir, ec))
      throw InputError(name + ": no such folder", "give an existing folder of plugin libraries (.so)", {dir});
    if (!fs::is_directory(dir, ec))
      throw InputError(name + ": is a file, not a folder",
                       "give the folder that holds the plugin libraries: " + fs::absolute(dir, ec).parent_path().string(),
                       {dir});
    out.push_back(dir);
  }
  return out;
}

std::shared_ptr<const Registry> registry_for(const std::vector<std::string>& extra) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const Registry>> cache;
  std::string key;
  for (const auto& d : extra) {
    std::error_code ec;
    key += fs::absolute(d, ec).string() + '\n';
  }
  const char* env = std::getenv("REGLAB_PLUGIN_PATH");
  key += std::string(1, '\0') + (env ? env : "");
  const std::lock_guard<std::mutex> lock(mutex);
  auto& slot = cache[key];
  if (!slot) slot = std::make_shared<const Registry>(Registry::with_default_paths(extra));
  return slot;
}

bool Interruption::check() {
  py::gil_scoped_acquire gil;
  if (pending_) return true;
  if (PyErr_CheckSignals() != 0) pending_.emplace();
  return pending_.has_value();
}

void Interruption::keep(py::error_already_set&& e) {
  if (!pending_) pending_.emplace(std::move(e));
}

void Interruption::rethrow() {
  if (!pending_) return;
  py::error_already_set e = std::move(*pending_);
  pending_.reset();
  throw e;
}

}  // namespace reglab::python
