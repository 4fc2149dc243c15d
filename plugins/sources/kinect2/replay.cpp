#include "replay.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "image_io.hpp"
#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/support/support.hpp"
#include "reglab/yaml_util.hpp"
#include "sim.hpp"
#include "trajectory_io.hpp"

namespace fs = std::filesystem;

namespace reglab::kinect2 {

namespace {

std::string lower(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

template <class T, class Key>
const T* nearest(const std::vector<T>& sorted, double t, Key key, double max_dt) {
  if (sorted.empty()) return nullptr;
  auto it = std::lower_bound(sorted.begin(), sorted.end(), t, [&](const T& a, double x) { return key(a) < x; });
  const T* best = nullptr;
  double bd = max_dt;
  for (auto c : {it, it == sorted.begin() ? it : std::prev(it)}) {
    if (c == sorted.end()) continue;
    const double d = std::abs(key(*c) - t);
    if (d <= bd) bd = d, best = &*c;
  }
  return best;
}

std::vector<fs::path> files_in(const fs::path& dir, const std::vector<std::string>& exts) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string ext = lower(e.path().extension().string());
    if (std::find(exts.begin(), exts.end(), ext) != exts.end()) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::optional<CameraIntrinsics> read_intrinsics_yaml(const std::string& file, double* depth_scale) {
  const YAML::Node root = parse_yaml(read_text_file(file), file);
  if (!root.IsMap()) throw InputError("the intrinsics file is not a YAML map", "write fx: ..., fy: ..., cx: ..., cy: ...", {file});
  check_keys(root, {"fx", "fy", "cx", "cy", "width", "height", "depth_scale", "min_depth", "max_depth"}, file,
             "intrinsics");
  CameraIntrinsics K;
  auto num = [&](const char* key, double def, bool required) {
    const YAML::Node n = root[key];
    if (!n) {
      if (required)
        throw InputError(std::string("the intrinsics file has no '") + key + "'", "give fx, fy, cx and cy (pixels)",
                         {file});
      return def;
    }
    const std::string s = scalar(n, file, key);
    char* end = nullptr;
    const double d = std::strtod(s.c_str(), &end);
    if (*end != '\0' || !std::isfinite(d) || d < 0)
      throw InputError(std::string("'") + key + "' is not a non-negative number", "write a number",
                       yaml_location(file, n));
    return d;
  };
  K.fx = num("fx", 0, true);
  K.fy = num("fy", 0, true);
  K.cx = num("cx", 0, true);
  K.cy = num("cy", 0, true);
  K.width = static_cast<int>(num("width", 0, false));
  K.height = static_cast<int>(num("height", 0, false));
  K.min_depth = num("min_depth", 0, false);
  K.max_depth = num("max_depth", 0, false);
  if (K.fx <= 0 || K.fy <= 0)
    throw InputError("fx and fy must be positive", "give the focal lengths in pixels", {file});
  const double s = num("depth_scale", 0, false);
  if (s > 0) *depth_scale = s;
  return K;
}

}  // namespace


Replay::Replay(const ReplayOptions& o) : options_(o) {
  if (o.path.empty())
    throw InputError("kinect2: mode replay needs a folder", "give `path: DIR` (TUM, Redwood, iai_kinect2 or PCD folder)");
  std::error_code ec;
  if (!fs::is_directory(o.path, ec))
    throw InputError("no such folder", "give the folder of a recorded sequence as `path`", {o.path});
  const fs::path dir(o.path);
  double yaml_scale = 0;
  const std::string kfile = !o.intrinsics.empty() ? o.intrinsics
                            : fs::exists(dir / "intrinsics.yaml") ? (dir / "intrinsics.yaml").string()
                                                                  : std::string();
  if (!kfile.empty()) yaml_intrinsics_ = read_intrinsics_yaml(kfile, &yaml_scale);

  format_ = o.format;
  if (format_ == "auto") {
    if (fs::exists(dir / "depth.txt") && fs::exists(dir / "rgb.txt"))
      format_ = "tum";
    else if (!files_in(dir, {".pcd", ".png"}).empty() && [&] {
               for (const auto& f : files_in(dir, {".pcd", ".png"})) {
                 const std::string s = f.filename().string();
                 if (s.find("_cloud.pcd") != std::string::npos || s.find("_depth.png") != std::string::npos) return true;
               }
               return false;
             }())
      format_ = "iai_kinect2";
    else if (fs::is_directory(dir / "depth") && !files_in(dir, {".log"}).empty())
      format_ = "redwood";
    else if (!files_in(dir, {".pcd"}).empty())
      format_ = "pcd";
    else
      throw InputError("cannot tell the format of this folder",
                       "expected rgb.txt + depth.txt (TUM), depth/ + *.log (Redwood), NNNN_cloud.pcd (iai_kinect2) "
                       "or *.pcd files; or set `format`",
                       {o.path});
  }
  scale_ = format_ == "tum" ? 5000 : 1000;
  if (yaml_scale > 0) scale_ = yaml_scale;
  if (o.depth_scale > 0) scale_ = o.depth_scale;

  if (format_ == "tum")
    open_tum();
  else if (format_ == "redwood")
    open_redwood();
  else if (format_ == "iai_kinect2")
    open_iai();
  else
    open_pcd();
  if (!o.trajectory.empty()) assign_poses_by_order(o.trajectory);
  if (items_.empty()) throw InputError("the folder holds no frames", "check the folder and `format`", {o.path});
  spdlog::info("kinect2 replay: {} frames of {} from {}", items_.size(), format_, o.path);
}

void Replay::open_tum() {
  const fs::path dir(options_.path);
  const std::string depth_file = (dir / "depth.txt").string(), rgb_file = (dir / "rgb.txt").string();
  for (const auto& f : {depth_file, rgb_file})
    if (!fs::exists(f)) throw InputError("a TUM folder needs this file", "add it or set `format`", {f});
  const auto depth = read_list(depth_file);
  auto rgb = read_list(rgb_file);
  std::sort(rgb.begin(), rgb.end(), [](const Stamped& a, const Stamped& b) { return a.t < b.t; });
  std::vector<StampedPose> gt;
  const fs::path gt_file = dir / "groundtruth.txt";
  if (fs::exists(gt_file)) gt = read_tum_trajectory(gt_file.string());
  const double dt = options_.max_time_difference;
  for (const auto& d : depth) {
    Item it;
    it.timestamp = d.t;
    it.depth = (dir / d.value).string();
    it.id = fs::path(d.value).stem().string();
    const Stamped* c = nearest(rgb, d.t, [](const Stamped& s) { return s.t; }, dt);
    const StampedPose* p = gt.empty() ? nullptr : nearest(gt, d.t, [](const StampedPose& s) { return s.t; }, dt);
    if (!c || (!gt.empty() && !p)) {
      if (options_.skip_unmatched) continue;
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.6f", d.t);
      throw InputError(std::string("unmatched timestamp ") + buf + ": no " + (!c ? "rgb.txt image" : "groundtruth.txt pose") +
                           " within " + std::to_string(dt) + " s",
                       "raise `max_time_difference`, or set `skip_unmatched: true` to drop such frames",
                       {depth_file, d.line, 0});
    }
    it.colour = (dir / c->value).string();
    if (p) it.pose = p->T;
    items_.push_back(std::move(it));
  }
}

void Replay::open_redwood() {
  const fs::path dir(options_.path);
  if (!fs::is_directory(dir / "depth"))
    throw InputError("a Redwood folder needs a depth/ folder of 16-bit PNGs", "add it or set `format`", {options_.path});
  const auto depth = files_in(dir / "depth", {".png"});
  std::vector<fs::path> colour;
  for (const char* c : {"color", "colour", "image", "rgb"})
    if (fs::is_directory(dir / c)) {
      colour = files_in(dir / c, {".png", ".jpg", ".jpeg"});
      break;
    }
  for (size_t i = 0; i < depth.size(); ++i) {
    Item it;
    it.id = depth[i].stem().string();
    it.depth = depth[i].string();
    if (colour.size() == depth.size()) it.colour = colour[i].string();
    it.timestamp = static_cast<double>(i) / 30.0;
    items_.push_back(std::move(it));
  }
  if (options_.trajectory.empty()) {
    const auto logs = files_in(dir, {".log"});
    if (!logs.empty()) {
      for (auto& [id, T] : read_redwood_log(logs.front().string()))
        if (id >= 0 && static_cast<size_t>(id) < items_.size()) items_[static_cast<size_t>(id)].pose = T;
    }
  }
}

void Replay::open_iai() {
  const fs::path dir(options_.path);
  std::map<std::string, Item> by_index;
  for (const auto& f : files_in(dir, {".pcd", ".png"})) {
    const std::string s = f.filename().string();
    const auto us = s.find('_');
    if (us == std::string::npos) continue;
    Item& it = by_index[s.substr(0, us)];
    it.id = s.substr(0, us);
    const std::string kind = s.substr(us + 1);
    if (kind == "cloud.pcd") it.cloud = f.string();
    else if (kind == "depth.png") it.depth = f.string();
    else if (kind == "color.png") it.colour = f.string();
  }
  for (auto& [_, it] : by_index)
    if (!it.cloud.empty() || !it.depth.empty()) {
      it.timestamp = static_cast<double>(items_.size()) / 30.0;
      items_.push_back(it);
    }
}

void Replay::open_pcd() {
  for (const auto& f : files_in(options_.path, {".pcd"})) {
    Item it;
    it.id = f.stem().string();
    it.cloud = f.string();
    it.timestamp = static_cast<double>(items_.size()) / 30.0;
    items_.push_back(std::move(it));
  }
  if (options_.trajectory.empty()) {
    const fs::path dir(options_.path);
    for (const char* name : {"groundtruth.txt", "poses.txt", "trajectory.log"})
      if (fs::exists(dir / name)) {
        assign_poses_by_order((dir / name).string());
        break;
      }
  }
}

void Replay::assign_poses_by_order(const std::string& file) {
  const auto poses = read_trajectory(file);
  if (poses.size() < items_.size())
    throw InputError("the trajectory has " + std::to_string(poses.size()) + " poses for " +
                         std::to_string(items_.size()) + " frames",
                     "give one pose per frame, in frame order", {file});
  for (size_t i = 0; i < items_.size(); ++i) items_[i].pose = poses[i];
}

CameraIntrinsics Replay::intrinsics_for(int width, int height, const std::string& file) const {
  if (yaml_intrinsics_) {
    CameraIntrinsics K = *yaml_intrinsics_;
    if ((K.width && K.width != width) || (K.height && K.height != height))
      throw InputError("the image is " + std::to_string(width) + "x" + std::to_string(height) +
                           " but the intrinsics are for " + std::to_string(K.width) + "x" + std::to_string(K.height),
                       "give intrinsics for this resolution", {file});
    K.width = width, K.height = height;
    return K;
  }
  const CameraIntrinsics k2 = kinect2_intrinsics(), ps = primesense_intrinsics();
  if (options_.camera == "kinect2" || (options_.camera == "auto" && width == k2.width && height == k2.height)) {
    if (width != k2.width || height != k2.height)
      throw InputError("the image is not 512x424, Kinect V2 depth resolution", "give an intrinsics YAML file", {file});
    return k2;
  }
  if (options_.camera == "primesense" || (options_.camera == "auto" && width == ps.width && height == ps.height)) {
    CameraIntrinsics K = ps;
    // the same focal length at another resolution scales with it (QVGA recordings)
    const double s = static_cast<double>(width) / ps.width;
    K.fx *= s, K.fy *= s, K.cx = (K.cx + 0.5) * s - 0.5, K.cy = (K.cy + 0.5) * s - 0.5;
    K.width = width, K.height = height;
    return K;
  }
  throw InputError("no intrinsics for a " + std::to_string(width) + "x" + std::to_string(height) + " image",
                   "give `intrinsics: FILE.yaml` (fx, fy, cx, cy) or put intrinsics.yaml in the folder", {file});
}

Frame Replay::frame(size_t index) const {
  const Item& it = items_.at(index);
  Frame f;
  f.id = it.id;
  f.timestamp = it.timestamp;
  f.T_world_frame = it.pose;
  if (!it.cloud.empty()) {
    Cloud::Ptr c = load_cloud(it.cloud);
    if (c->height > 1) {
      try {
        f.intrinsics = intrinsics_for(static_cast<int>(c->width), static_cast<int>(c->height), it.cloud);
      } catch (const InputError&) {
        // an organized cloud is usable without intrinsics
      }
    }
    f.cloud = c;
    return f;
  }
  const DepthImage d = read_depth_png(it.depth);
  const CameraIntrinsics K = intrinsics_for(d.width, d.height, it.depth);
  ColourImage col;
  if (!it.colour.empty()) {
    col = read_colour_image(it.colour);
    if (col.width != d.width || col.height != d.height) {
      support::warn_once("kinect2.replay.colour_size",
                         "kinect2 replay: colour images differ in size from depth (not registered); frames come without colour");
      col = {};
    }
  }
  auto cloud = std::make_shared<Cloud>(static_cast<uint32_t>(d.width), static_cast<uint32_t>(d.height));
  cloud->is_dense = false;
  constexpr float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < d.height; ++v)
    for (int u = 0; u < d.width; ++u) {
      const size_t i = static_cast<size_t>(v) * d.width + u;
      Point& p = (*cloud)[i];
      p.normal_x = p.normal_y = p.normal_z = p.curvature = nan;
      p.r = p.g = p.b = 0;
      p.a = 255;
      if (d.data[i] == 0) {
        p.x = p.y = p.z = nan;
        continue;
      }
      const double z = d.data[i] / scale_;
      p.x = static_cast<float>((u - K.cx) * z / K.fx);
      p.y = static_cast<float>((v - K.cy) * z / K.fy);
      p.z = static_cast<float>(z);
      if (!col.rgb.empty()) p.r = col.rgb[3 * i], p.g = col.rgb[3 * i + 1], p.b = col.rgb[3 * i + 2];
    }
  f.intrinsics = K;
  f.cloud = cloud;
  return f;
}

// ---------------------------------------------------------------------------

Recorder::Recorder(const std::string& dir, const CameraIntrinsics& K) : dir_(dir), K_(K) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw InputError("the output path exists and is not a folder", "give a folder", {dir});
  for (const char* sub : {"rgb", "depth", "cloud"}) fs::create_directories(fs::path(dir) / sub, ec);
  if (ec) throw RuntimeError("cannot create " + dir + ": " + ec.message());
  std::ofstream(fs::path(dir) / "rgb.txt") << "# colour images (registered to depth)\n# timestamp filename\n";
  std::ofstream(fs::path(dir) / "depth.txt") << "# depth images, 16-bit, metres x 5000\n# timestamp filename\n";
  std::ofstream(fs::path(dir) / "groundtruth.txt") << "# ground truth T_world_frame\n# timestamp tx ty tz qx qy qz qw\n";
  std::ofstream(fs::path(dir) / "trajectory.log");
}

void Recorder::write_intrinsics(const CameraIntrinsics& K) const {
  std::ofstream y(fs::path(dir_) / "intrinsics.yaml");
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "# camera of these frames; depth PNG value / depth_scale = metres\nfx: %.6f\nfy: %.6f\ncx: %.6f\n"
                "cy: %.6f\nwidth: %d\nheight: %d\ndepth_scale: %g\nmin_depth: %g\nmax_depth: %g\n",
                K.fx, K.fy, K.cx, K.cy, K.width, K.height, kDepthScale, K.min_depth, K.max_depth);
  y << buf;
}

void Recorder::write(const Frame& frame) {
  const Cloud& c = *frame.cloud;
  if (count_ == 0) {
    // the first frame's own intrinsics (a replayed TUM sequence is not a Kinect V2)
    CameraIntrinsics K = frame.intrinsics ? *frame.intrinsics : K_;
    K.width = static_cast<int>(c.width), K.height = static_cast<int>(c.height);
    if (frame.intrinsics || (K.width == K_.width && K.height == K_.height)) write_intrinsics(K);
  }
  const int W = static_cast<int>(c.width), H = static_cast<int>(c.height);
  char name[32];
  std::snprintf(name, sizeof name, "%06d", count_);
  DepthImage d;
  ColourImage col;
  d.width = col.width = W;
  d.height = col.height = H;
  d.data.assign(static_cast<size_t>(W) * H, 0);
  col.rgb.assign(static_cast<size_t>(W) * H * 3, 0);
  for (size_t i = 0; i < c.size(); ++i) {
    const Point& p = c[i];
    if (!std::isfinite(p.z) || p.z <= 0) continue;
    d.data[i] = static_cast<uint16_t>(std::min(65535.0, std::round(p.z * kDepthScale)));
    col.rgb[3 * i] = p.r, col.rgb[3 * i + 1] = p.g, col.rgb[3 * i + 2] = p.b;
  }
  const fs::path dir(dir_);
  write_depth_png((dir / "depth" / (std::string(name) + ".png")).string(), d);
  write_colour_png((dir / "rgb" / (std::string(name) + ".png")).string(), col);
  save_cloud((dir / "cloud" / (std::string(name) + ".pcd")).string(), c);
  char ts[64];
  std::snprintf(ts, sizeof ts, "%.6f", frame.timestamp);
  std::ofstream(dir / "rgb.txt", std::ios::app) << ts << " rgb/" << name << ".png\n";
  std::ofstream(dir / "depth.txt", std::ios::app) << ts << " depth/" << name << ".png\n";
  if (frame.T_world_frame) {
    const Eigen::Isometry3d& T = *frame.T_world_frame;
    const Eigen::Quaterniond q(T.linear());
    const Eigen::Vector3d t = T.translation();
    char line[256];
    std::snprintf(line, sizeof line, "%s %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", ts, t.x(), t.y(), t.z(), q.x(), q.y(),
                  q.z(), q.w());
    std::ofstream(dir / "groundtruth.txt", std::ios::app) << line;
    std::ofstream log(dir / "trajectory.log", std::ios::app);
    log << count_ << " " << count_ << " " << count_ + 1 << "\n";
    for (int r = 0; r < 4; ++r) {
      std::snprintf(line, sizeof line, "%.9f %.9f %.9f %.9f\n", T.matrix()(r, 0), T.matrix()(r, 1), T.matrix()(r, 2),
                    T.matrix()(r, 3));
      log << line;
    }
  }
  ++count_;
}

}  // namespace reglab::kinect2
