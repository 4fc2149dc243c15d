// Kinect V2 source: simulate (ray-cast room or mesh with the sensor's noise),
// replay (TUM, Redwood, iai_kinect2, PCD folders) or live (libfreenect2).
#include <spdlog/spdlog.h>

#include <cmath>
#include <random>

#include "live.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"
#include "replay.hpp"
#include "sim.hpp"

namespace {

using reglab::InputError;
using reglab::kinect2::NoiseModel;
constexpr double kPi = 3.14159265358979323846;

uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Camera orientation in a z-up world: looking along yaw (about z) tilted up by
// `tilt`; camera axes x right, y down, z forward.
Eigen::Matrix3d look(double yaw, double tilt) {
  const Eigen::Vector3d f(std::cos(yaw) * std::cos(tilt), std::sin(yaw) * std::cos(tilt), std::sin(tilt));
  const Eigen::Vector3d r(std::sin(yaw), -std::cos(yaw), 0);
  Eigen::Matrix3d R;
  R.col(0) = r;
  R.col(1) = f.cross(r);
  R.col(2) = f;
  return R;
}

std::vector<double> parse_numbers(const std::string& s, const std::string& what, size_t min, size_t max) {
  std::vector<double> v;
  std::string tok;
  std::string t = s;
  for (auto& c : t)
    if (c == ',') c = ' ';
  std::istringstream ls(t);
  while (ls >> tok) {
    char* end = nullptr;
    const double d = std::strtod(tok.c_str(), &end);
    if (*end != '\0' || !std::isfinite(d))
      throw InputError("kinect2: " + what + ": '" + tok + "' is not a number", "write numbers separated by spaces");
    v.push_back(d);
  }
  if (v.size() < min || v.size() > max)
    throw InputError("kinect2: " + what + " needs " + std::to_string(min) +
                         (max > min ? "-" + std::to_string(max) : std::string()) + " numbers, got " +
                         std::to_string(v.size()),
                     "see `reglab plugins kinect2`");
  return v;
}

// Every parameter, read once when the source is built, whatever the mode: a
// misspelt name then fails in the contract suite (which builds the plugin with
// its defaults), not only on the branch that reads it.
struct Settings {
  std::string mode, record, scene, trajectory, pan, poses;
  long long threads = 0, seed = 1, max_frames = 0, views = 24;
  std::vector<std::string> centre, waypoints;
  bool height_given = false;
  double height = 1.4, radius = 1.0, tilt = 0, start_yaw = 0, jitter_translation = 0, jitter_rotation = 0;
  bool noise = true;
  NoiseModel noise_model;  // the noise terms when `noise` is on
  double min_depth = 0.5, max_depth = 4.5;
  reglab::kinect2::ReplayOptions replay;
  std::string serial;
};

Settings read_settings(const reglab::Params& p) {
  Settings s;
  s.mode = p.str("mode");
  s.threads = p.integer("threads");
  s.seed = p.integer("seed");
  s.max_frames = p.integer("max_frames");
  s.record = p.str("record");
  s.scene = p.str("scene");
  s.trajectory = p.str("trajectory");
  s.views = p.integer("views");
  s.pan = p.str("pan");
  s.centre = p.list("centre");
  s.height_given = p.given("height");
  s.height = p.length("height").value;
  s.radius = p.length("radius").value;
  s.tilt = p.angle("tilt");
  s.start_yaw = p.angle("start_yaw");
  s.jitter_translation = p.length("jitter_translation").value;
  s.jitter_rotation = p.angle("jitter_rotation");
  s.waypoints = p.list("waypoints");
  s.poses = p.str("poses");
  s.noise = p.boolean("noise");
  s.noise_model.axial_scale = p.real("axial_noise");
  s.noise_model.lateral_px = p.real("lateral_noise");
  s.noise_model.flying_probability = p.real("flying_pixels");
  s.noise_model.edge_threshold = p.length("edge_threshold").value;
  s.noise_model.dropout_scale = p.real("dropout");
  s.noise_model.grazing_start = p.angle("grazing_start");
  s.noise_model.grazing_end = p.angle("grazing_end");
  s.noise_model.random_dropout = p.real("random_dropout");
  s.noise_model.colour_sigma = p.real("colour_noise");
  s.min_depth = p.length("min_depth").value;
  s.max_depth = p.length("max_depth").value;
  s.replay.path = p.str("path");
  s.replay.format = p.str("format");
  s.replay.intrinsics = p.str("intrinsics");
  s.replay.camera = p.str("camera");
  s.replay.depth_scale = p.real("depth_scale");
  s.replay.max_time_difference = p.real("max_time_difference");
  s.replay.skip_unmatched = p.boolean("skip_unmatched");
  s.replay.trajectory = s.poses;
  s.serial = p.str("serial");
  return s;
}

std::vector<Eigen::Isometry3d> make_trajectory(const Settings& p, const reglab::kinect2::Scene& scene) {
  const std::string& kind = p.trajectory;
  std::vector<Eigen::Isometry3d> poses;
  if (kind == "poses") {
    if (p.poses.empty())
      throw InputError("kinect2: trajectory 'poses' needs a poses file", "give `poses: FILE` (TUM, 4x4 rows or .log)");
    return reglab::kinect2::read_trajectory(p.poses);
  }
  const int n = static_cast<int>(p.views);
  if (kind == "pan360") {
    Eigen::Vector2d c = scene.view_centre.head<2>().cast<double>();
    if (!p.centre.empty()) {
      const auto v = parse_numbers(p.centre.size() == 1 ? p.centre[0] : [&] {
        std::string s;
        for (const auto& x : p.centre) s += x + " ";
        return s;
      }(), "centre", 2, 2);
      c = Eigen::Vector2d(v[0], v[1]);
    }
    const double h = p.height_given || scene.name != "room" ? p.height : scene.view_centre.z();
    const double tilt = p.tilt, yaw0 = p.start_yaw;
    const double radius = p.radius;
    const bool orbit = p.pan == "orbit";
    for (int k = 0; k < n; ++k) {
      const double a = yaw0 + 2 * kPi * k / n;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      if (orbit) {
        T.translation() = Eigen::Vector3d(c.x() + radius * std::cos(a), c.y() + radius * std::sin(a), h);
        T.linear() = look(a + kPi, tilt);
      } else {
        T.translation() = Eigen::Vector3d(c.x(), c.y(), h);
        T.linear() = look(a, tilt);
      }
      poses.push_back(T);
    }
  } else {  // path
    const auto& wp = p.waypoints;
    if (wp.size() < 2)
      throw InputError("kinect2: trajectory 'path' needs at least two waypoints",
                       "give `waypoints: [\"x y z yaw_deg [tilt_deg]\", ...]`");
    std::vector<Eigen::Vector3d> pos;
    std::vector<Eigen::Quaterniond> rot;
    for (const auto& w : wp) {
      const auto v = parse_numbers(w, "waypoint '" + w + "'", 4, 5);
      pos.emplace_back(v[0], v[1], v[2]);
      rot.emplace_back(look(v[3] * kPi / 180, v.size() > 4 ? v[4] * kPi / 180 : p.tilt));
    }
    std::vector<double> s(1, 0.0);
    for (size_t i = 1; i < pos.size(); ++i) s.push_back(s.back() + std::max(1e-9, (pos[i] - pos[i - 1]).norm()));
    for (int k = 0; k < n; ++k) {
      const double at = n == 1 ? 0 : s.back() * k / (n - 1);
      size_t i = 0;
      while (i + 2 < s.size() && s[i + 1] < at) ++i;
      const double f = std::clamp((at - s[i]) / (s[i + 1] - s[i]), 0.0, 1.0);
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = pos[i] + f * (pos[i + 1] - pos[i]);
      T.linear() = rot[i].slerp(f, rot[i + 1]).toRotationMatrix();
      poses.push_back(T);
    }
  }
  // hand-held jitter, seeded apart from the sensor noise
  const double jt = p.jitter_translation, jr = p.jitter_rotation;
  if (jt > 0 || jr > 0) {
    std::mt19937_64 rng(splitmix64(static_cast<uint64_t>(p.seed) ^ 0x7261796a6974ull));
    std::normal_distribution<double> g(0, 1);
    for (auto& T : poses) {
      const Eigen::Vector3d dt(g(rng) * jt, g(rng) * jt, g(rng) * jt);
      const Eigen::Vector3d w(g(rng) * jr, g(rng) * jr, g(rng) * jr);
      T.translation() += dt;
      if (w.norm() > 0) T.linear() = T.linear() * Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    }
  }
  return poses;
}

class Kinect2 : public reglab::Source {
 public:
  explicit Kinect2(const reglab::Params& params) : Kinect2(read_settings(params)) {}
  explicit Kinect2(const Settings& s) : mode_(s.mode) {
    threads_ = reglab::support::threads(s.threads);
    seed_ = static_cast<uint64_t>(s.seed);
    max_frames_ = static_cast<size_t>(s.max_frames);
    if (mode_ == "simulate") {
      auto scene = s.scene == "room" ? reglab::kinect2::make_room() : reglab::kinect2::load_mesh_scene(s.scene);
      poses_ = make_trajectory(s, scene);
      sim_ = std::make_unique<reglab::kinect2::Simulator>(std::move(scene), threads_);
      K_ = reglab::kinect2::kinect2_intrinsics();
      K_.min_depth = s.min_depth;
      K_.max_depth = s.max_depth;
      if (K_.max_depth <= K_.min_depth)
        throw InputError("kinect2: max_depth must exceed min_depth", "the Kinect V2 range is 0.5-4.5 m");
      noise_ = s.noise ? s.noise_model : NoiseModel::none();
      if (max_frames_ > 0 && poses_.size() > max_frames_) poses_.resize(max_frames_);
      spdlog::info("kinect2 simulate: scene '{}', {} triangles, {} views", sim_->scene().name,
                   sim_->scene().mesh.triangles.size(), poses_.size());
    } else if (mode_ == "replay") {
      replay_ = std::make_unique<reglab::kinect2::Replay>(s.replay);
    } else {
      live_ = reglab::kinect2::open_live(s.serial);
    }
    if (!s.record.empty())
      recorder_ = std::make_unique<reglab::kinect2::Recorder>(s.record,
                                                              sim_ ? K_ : reglab::kinect2::kinect2_intrinsics());
  }

  std::optional<reglab::Frame> next() override {
    const auto n = size();
    if (n && next_ >= *n) return std::nullopt;
    std::optional<reglab::Frame> f;
    if (sim_) {
      reglab::Frame fr;
      char id[32];
      std::snprintf(id, sizeof id, "sim-%04zu", next_);
      fr.id = id;
      fr.intrinsics = K_;
      fr.T_world_frame = poses_[next_];
      fr.timestamp = static_cast<double>(next_) / 30.0;
      fr.cloud = sim_->render(poses_[next_], K_, noise_, splitmix64(seed_ ^ splitmix64(next_)));
      f = std::move(fr);
    } else if (replay_) {
      f = replay_->frame(next_);
    } else {
      f = live_->grab();
    }
    ++next_;
    if (f && recorder_) recorder_->write(*f);
    return f;
  }

  std::optional<size_t> size() const override {
    if (sim_) return poses_.size();
    if (replay_) return max_frames_ > 0 ? std::min(max_frames_, replay_->size()) : replay_->size();
    if (max_frames_ > 0) return max_frames_;
    return std::nullopt;
  }

 private:
  std::string mode_;
  int threads_ = 1;
  uint64_t seed_ = 0;
  size_t max_frames_ = 0, next_ = 0;
  std::vector<Eigen::Isometry3d> poses_;
  std::unique_ptr<reglab::kinect2::Simulator> sim_;
  reglab::CameraIntrinsics K_;
  NoiseModel noise_;
  std::unique_ptr<reglab::kinect2::Replay> replay_;
  std::unique_ptr<reglab::kinect2::Live> live_;
  std::unique_ptr<reglab::kinect2::Recorder> recorder_;
};

}  // namespace

using namespace reglab;
REGLAB_PLUGIN(
    Kinect2, "kinect2", "1.0.0",
    "Kinect V2 frames: simulated (ray-cast room or mesh, Fankhauser noise), replayed (TUM/Redwood/iai_kinect2/PCD) or live",
    {p_enum("mode", "simulate", {"simulate", "replay", "live"}, "where frames come from"),
     p_int("threads", 0, 0, 256, "OpenMP threads for simulation (0 = this run's share of the thread budget)"),
     p_int("seed", 1, 0, 9.0e15, "simulation seed: the same seed gives the same frames"),
     p_int("max_frames", 0, 0, 1.0e9, "stop after this many frames (0 = all; live: unbounded)"),
     p_string("record", "", "also write every frame to this folder (PCD + depth/colour PNG + TUM/Redwood poses)"),
     // simulate
     p_string("scene", "room", "simulate: 'room' (built-in furnished room) or a .ply/.obj mesh, world z up"),
     p_enum("trajectory", "pan360", {"pan360", "path", "poses"}, "simulate: camera trajectory"),
     p_int("views", 24, 1, 100000, "simulate: number of views of pan360 / path"),
     p_enum("pan", "turn", {"turn", "orbit"}, "pan360: turn in place at `centre`, or orbit around it looking inward"),
     p_list("centre", {}, "pan360: 'x y' of the turn / orbit centre (default: the scene's centre)"),
     p_length("height", "1.4", 0.0, 1000.0, "pan360: camera height (room default 1.4 m)"),
     p_length("radius", "1.0", 0.0, 1000.0, "pan360 orbit: circle radius"),
     p_angle("tilt", "-10deg", -89, 89, "pan360 / path: camera pitch, negative looks down"),
     p_angle("start_yaw", "0deg", -360, 360, "pan360: yaw of the first view"),
     p_length("jitter_translation", "0", 0.0, 1.0, "hand-held jitter: std of the position per axis"),
     p_angle("jitter_rotation", "0deg", 0, 30, "hand-held jitter: std of the rotation per axis"),
     p_list("waypoints", {}, "path: 'x y z yaw_deg [tilt_deg]' per waypoint, interpolated over `views` poses"),
     p_string("poses", "", "trajectory poses (simulate) or replay override: TUM, 16 numbers a line, or .log"),
     p_bool("noise", true, "simulate: false turns every noise term off (exact depth)"),
     p_double("axial_noise", 1.0, 0.0, 100.0, "scale of the axial noise sigma_z(z, theta) of Fankhauser 2015"),
     p_double("lateral_noise", 1.6, 0.0, 20.0, "lateral noise std in pixels (0 = off)", "px"),
     p_double("flying_pixels", 0.5, 0.0, 1.0, "probability that a depth-edge pixel returns a mixed depth (0 = off)"),
     p_length("edge_threshold", "5cm", 0.001, 10.0, "depth jump between neighbours that makes a depth edge"),
     p_double("dropout", 1.0, 0.0, 1.0, "scale of the grazing-angle dropout probability (0 = off)"),
     p_angle("grazing_start", "70deg", 0, 90, "incidence angle where dropout begins"),
     p_angle("grazing_end", "85deg", 0, 90, "incidence angle where every pixel drops out"),
     p_double("random_dropout", 0.0, 0.0, 1.0, "extra dropout probability for any pixel"),
     p_double("colour_noise", 0.01, 0.0, 1.0, "colour noise std per channel (0..1 units)"),
     p_length("min_depth", "0.5", 0.0, 100.0, "closest valid depth (Kinect V2: 0.5 m)"),
     p_length("max_depth", "4.5", 0.0, 100.0, "farthest valid depth (Kinect V2: 4.5 m)"),
     // replay
     p_string("path", "", "replay: the recorded folder"),
     p_enum("format", "auto", {"auto", "tum", "redwood", "iai_kinect2", "pcd"}, "replay: folder layout"),
     p_string("intrinsics", "", "replay: YAML with fx fy cx cy [width height depth_scale]; default <path>/intrinsics.yaml"),
     p_enum("camera", "auto", {"auto", "kinect2", "primesense"}, "replay: default intrinsics (auto: by image size)"),
     p_double("depth_scale", 0.0, 0.0, 1.0e6, "replay: depth PNG units per metre (0 = TUM 5000, others 1000)"),
     p_double("max_time_difference", 0.02, 0.0, 10.0, "replay TUM: association tolerance", "s"),
     p_bool("skip_unmatched", false, "replay TUM: drop frames without an rgb/pose match instead of failing"),
     // live
     p_string("serial", "", "live: device serial (default: the first Kinect V2)")})
