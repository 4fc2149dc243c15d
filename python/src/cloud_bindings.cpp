// reglab.Cloud (points, colours and normals as numpy views of the PCL buffer),
// reglab.Frame (a cloud with its id, pose and camera) and cloud file I/O.
#include <cstddef>

#include "bindings.hpp"
#include "reglab/cloud.hpp"

namespace reglab::python {

using namespace pybind11::literals;

namespace {

// A strided view of one field of every point: no copy; `owner` (the Python
// Cloud) stays alive as long as the view does.
py::array field_view(py::handle owner, Cloud& cloud, py::dtype dtype, std::size_t offset, py::ssize_t column_stride) {
  static Point empty;  // a valid address for a view of no rows
  auto* base = reinterpret_cast<char*>(cloud.empty() ? &empty : &cloud.points[0]);
  const std::vector<py::ssize_t> shape = {static_cast<py::ssize_t>(cloud.size()), 3};
  const std::vector<py::ssize_t> strides = {static_cast<py::ssize_t>(sizeof(Point)), column_stride};
  return py::array(dtype, shape, strides, base + offset, owner);
}

std::string cloud_repr(const Cloud& c) {
  std::string s = "<reglab.Cloud " + std::to_string(c.size()) + " points";
  if (c.height > 1) s += " (" + std::to_string(c.width) + " x " + std::to_string(c.height) + ")";
  if (has_normals(c)) s += ", normals";
  if (has_colour(c)) s += ", colours";
  return s + ">";
}

py::object intrinsics_dict(const std::optional<CameraIntrinsics>& k) {
  if (!k) return py::none();
  return py::dict("fx"_a = k->fx, "fy"_a = k->fy, "cx"_a = k->cx, "cy"_a = k->cy, "width"_a = k->width,
                  "height"_a = k->height, "min_depth"_a = k->min_depth, "max_depth"_a = k->max_depth);
}

Cloud::Ptr mutable_cloud(const Cloud::ConstPtr& c) { return std::const_pointer_cast<Cloud>(c); }

void bind_cloud_class(py::module_& m) {
  py::class_<Cloud, std::shared_ptr<Cloud>>(m, "Cloud", R"doc(
A point cloud: points with colours and normals (PCL's PointXYZRGBNormal layout).

``points``, ``colors`` and ``normals`` are numpy views of the cloud's own
buffer (no copy): writing into them changes the cloud. Missing normals are NaN,
missing colour is black. Organized clouds (from a camera) keep their
``width`` x ``height`` pixel grid, with NaN points where the depth was invalid.

    cloud = reglab.Cloud(points)                  # (N, 3) float32 or float64
    cloud = reglab.Cloud(points, colors=rgb, normals=n)
    cloud = reglab.read_cloud("scan.pcd")
    cloud = reglab.Cloud.from_open3d(pcd)         # and cloud.to_open3d()
)doc")
      .def(py::init([](py::handle points, py::handle colors, py::handle normals) {
             return cloud_from_arrays(points, colors, normals, "points");
           }),
           "points"_a, "colors"_a = py::none(), "normals"_a = py::none(),
           R"doc(Copies (N, 3) arrays into a new cloud.

points: float32 or float64, C-contiguous; rows with NaN are invalid points.
colors: uint8 (0-255) or float (0-1), one row per point; default black.
normals: float32 or float64, one row per point; default NaN (none).
Raises TypeError for a wrong dtype or type, ValueError for a wrong shape, a
non-contiguous array, mismatched rows or no finite point.)doc")
      .def("__len__", [](const Cloud& c) { return c.size(); })
      .def("__repr__", &cloud_repr)
      .def_property_readonly("width", [](const Cloud& c) { return c.width; },
                             "Columns of an organized cloud (the point count for an unorganized one).")
      .def_property_readonly("height", [](const Cloud& c) { return c.height; },
                             "Rows of an organized cloud (1 for an unorganized one).")
      .def_property_readonly("is_organized", [](const Cloud& c) { return c.height > 1; },
                             "True for a camera's pixel grid (width x height).")
      .def_property_readonly(
          "points",
          [](py::object self) {
            return field_view(self, self.cast<Cloud&>(), py::dtype::of<float>(), offsetof(Point, x), sizeof(float));
          },
          "(N, 3) float32 view of the points (no copy, writable).")
      .def_property_readonly(
          "normals",
          [](py::object self) {
            return field_view(self, self.cast<Cloud&>(), py::dtype::of<float>(), offsetof(Point, normal_x),
                              sizeof(float));
          },
          "(N, 3) float32 view of the normals (no copy, writable); NaN where there are none.")
      .def_property_readonly(
          "colors",
          [](py::object self) {
            // PCL stores b, g, r, a: the view starts at r and steps backwards
            return field_view(self, self.cast<Cloud&>(), py::dtype::of<std::uint8_t>(), offsetof(Point, r), -1);
          },
          "(N, 3) uint8 view of the colours, RGB (no copy, writable).")
      .def_property_readonly("has_normals", [](const Cloud& c) { return has_normals(c); },
                             "True when at least one point has a finite normal.")
      .def_property_readonly("has_colors", [](const Cloud& c) { return has_colour(c); },
                             "True when at least one point is not black.")
      .def("copy", [](const Cloud& c) { return std::make_shared<Cloud>(c); }, "A deep copy.")
      .def(
          "transformed",
          [](const Cloud& c, py::handle T) {
            const Eigen::Isometry3d iso = isometry_from_object(T, "T");
            py::gil_scoped_release release;
            return transformed(c, iso);
          },
          "T"_a, "A copy with points, normals and the sensor pose mapped by the 4x4 rigid transform T.")
      .def(
          "remove_non_finite", [](const Cloud& c) { return remove_non_finite(c); },
          "A copy without the NaN / infinite points (unorganized).")
      .def(
          "resolution",
          [](const Cloud::Ptr& c) {
            py::gil_scoped_release release;
            return cloud_resolution(Cloud::ConstPtr(c));
          },
          "Mean distance to the nearest neighbour in metres (what `Nres` lengths multiply).");
}

void bind_frame_class(py::module_& m) {
  py::class_<Frame, std::shared_ptr<Frame>>(m, "Frame", R"doc(
One view: a cloud with its id, timestamp, ground-truth pose (when known) and
camera intrinsics (when it came from a camera). reglab.simulate() returns
Frames; register() and reconstruct() accept them, and use two Frames' poses
as the ground truth of their pair.
)doc")
      .def(py::init([](py::handle cloud, py::handle pose, std::string id, double timestamp) {
             Frame f = frame_from_object(cloud, "cloud");
             if (!pose.is_none()) f.T_world_frame = isometry_from_object(pose, "pose");
             if (!id.empty()) f.id = std::move(id);
             f.timestamp = timestamp;
             return f;
           }),
           "cloud"_a, "pose"_a = py::none(), "id"_a = "", "timestamp"_a = 0.0,
           "A frame of a Cloud (or an (N, 3) array), with an optional 4x4 T_world_frame pose.")
      .def_readonly("id", &Frame::id, "The source's name for the view.")
      .def_readonly("timestamp", &Frame::timestamp, "Seconds, as the source gives them.")
      .def_property_readonly("cloud", [](const Frame& f) { return mutable_cloud(f.cloud); }, "The view's Cloud.")
      .def_property_readonly(
          "pose",
          [](const Frame& f) -> py::object {
            if (!f.T_world_frame) return py::none();
            return to_numpy(*f.T_world_frame);
          },
          "Ground-truth T_world_frame (4x4 numpy), or None.")
      .def_property_readonly("intrinsics", [](const Frame& f) { return intrinsics_dict(f.intrinsics); },
                             "The camera's fx, fy, cx, cy, width, height, min/max depth (dict), or None.")
      .def("__repr__", [](const Frame& f) {
        return "<reglab.Frame '" + f.id + "' " + std::to_string(f.cloud ? f.cloud->size() : 0) + " points" +
               (f.T_world_frame ? ", pose" : "") + ">";
      });
}

}  // namespace

void bind_clouds(py::module_& m) {
  bind_cloud_class(m);
  bind_frame_class(m);
  m.def(
      "read_cloud",
      [](py::handle path) {
        const std::string file = path_argument(path, "path");
        py::gil_scoped_release release;
        return load_cloud(file);
      },
      "path"_a, R"doc(Reads a .pcd or .ply file into a Cloud.

Raises reglab.InputError (with file and fix) for a missing, unreadable,
truncated or empty file, as `reglab run` does.)doc");
  m.def(
      "write_cloud",
      [](py::handle path, py::handle cloud) {
        const std::string file = path_argument(path, "path");
        const Frame f = frame_from_object(cloud, "cloud");
        py::gil_scoped_release release;
        save_cloud(file, *f.cloud);
      },
      "path"_a, "cloud"_a, "Writes a Cloud (or a Frame's) to .ply or .pcd (binary, atomically: a reader sees the "
                           "old or the complete new file).");
}

}  // namespace reglab::python
