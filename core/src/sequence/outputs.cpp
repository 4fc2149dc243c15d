// The files `reglab reconstruct` writes (DESIGN 6b): trajectories in TUM and
// Redwood formats, poses and pose graph as JSON, the merged model, the metrics and
// two pictures (gnuplot for the trajectory, a libpng point splat for the model).
#include <png.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <nlohmann/json.hpp>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/engine/sequence/outputs.hpp"
#include "caption.hpp"

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace reglab {

namespace {

json matrix_json(const Eigen::Matrix4d& m) {
  json rows = json::array();
  for (int i = 0; i < 4; ++i) rows.push_back({m(i, 0), m(i, 1), m(i, 2), m(i, 3)});
  return rows;
}
json matrix6_json(const Matrix6d& m) {
  json rows = json::array();
  for (int i = 0; i < 6; ++i) {
    json r = json::array();
    for (int j = 0; j < 6; ++j) r.push_back(m(i, j));
    rows.push_back(r);
  }
  return rows;
}

json metrics_json(const TrajectoryMetrics& m) {
  return {{"ate_rmse_m", m.ate_rmse_m},
          {"ate_mean_m", m.ate_mean_m},
          {"ate_max_m", m.ate_max_m},
          {"rpe_delta", m.rpe_delta},
          {"rpe_translation_rmse_m", m.rpe_translation_rmse_m},
          {"rpe_translation_mean_m", m.rpe_translation_mean_m},
          {"rpe_rotation_rmse_deg", m.rpe_rotation_rmse_deg},
          {"rpe_rotation_mean_deg", m.rpe_rotation_mean_deg},
          {"final_drift_m", m.final_drift_m},
          {"final_rotation_drift_deg", m.final_rotation_drift_deg},
          {"cumulative_error_m", m.cumulative_error_m},
          {"rotation_error_deg", m.rotation_error_deg}};
}

std::ofstream open_out(const fs::path& p) {
  std::ofstream out(p);
  if (!out) throw RuntimeError("cannot write " + p.string());
  out << std::setprecision(9);
  return out;
}

void write_tum(const SequenceResult& r, const fs::path& p) {
  auto out = open_out(p);
  out << "# timestamp tx ty tz qx qy qz qw (T_world_frame, reglab reconstruct)\n";
  for (const auto& v : r.views) {
    const Eigen::Quaterniond q(v.pose.linear());
    const Eigen::Vector3d t = v.pose.translation();
    out << (v.timestamp != 0 ? v.timestamp : static_cast<double>(v.index)) << ' ' << t.x() << ' ' << t.y() << ' '
        << t.z() << ' ' << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
  }
}

// Redwood / Open3D trajectory: "i i i+1" then the 4x4 T_world_frame per view.
void write_log(const SequenceResult& r, const fs::path& p) {
  auto out = open_out(p);
  for (const auto& v : r.views) {
    out << v.index << ' ' << v.index << ' ' << v.index + 1 << '\n';
    const Eigen::Matrix4d m = v.pose.matrix();
    for (int i = 0; i < 4; ++i) out << m(i, 0) << ' ' << m(i, 1) << ' ' << m(i, 2) << ' ' << m(i, 3) << '\n';
  }
}

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

// Top-down (along `up`) plane axes: e1, e2 orthonormal, perpendicular to up.
std::pair<Eigen::Vector3d, Eigen::Vector3d> plane_axes(const Eigen::Vector3d& up) {
  const Eigen::Vector3d u = up.normalized();
  Eigen::Vector3d e1 = std::abs(u.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  e1 = (e1 - e1.dot(u) * u).normalized();
  const Eigen::Vector3d e2 = u.cross(e1);
  return {e1, e2};
}

// model_top.png's caption: the up axis and where it came from.
std::string up_caption(const SequenceResult& r) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(2) << "up (" << r.up.x() << ", " << r.up.y() << ", " << r.up.z()
    << "): " << r.up_source;
  return s.str();
}

// The height along `up` above which model points are dropped from the top-down
// pictures: a little above the highest camera, so a ceiling does not hide the room.
double top_down_cut(const SequenceResult& r) {
  double cam = -1e18;
  for (const auto& v : r.views) cam = std::max(cam, v.pose.translation().dot(r.up.normalized()));
  return cam + 0.5;
}

void write_trajectory_png(const SequenceResult& r, const fs::path& dir) {
  if (!have_gnuplot()) {
    spdlog::warn("gnuplot is not installed: trajectory.png not written (scripts/setup installs gnuplot-nox)");
    return;
  }
  // not a structured binding: the lambda below captures them, which C++17 (and clang) forbid
  const auto axes = plane_axes(r.up);
  const Eigen::Vector3d e1 = axes.first, e2 = axes.second;
  const bool room = r.model && !r.model->empty();
  // positions and short optical-axis segments: a pan in place is otherwise one dot
  {
    auto out = open_out(dir / "trajectory_plot.dat");
    auto block = [&](auto pose_of) {
      for (const auto& v : r.views) {
        const Eigen::Isometry3d T = pose_of(v);
        const Eigen::Vector3d p = T.translation(), z = T.linear().col(2);
        out << p.dot(e1) << ' ' << p.dot(e2) << ' ' << 0.25 * z.dot(e1) << ' ' << 0.25 * z.dot(e2) << '\n';
      }
      out << "\n\n";
    };
    block([](const ViewRecord& v) { return v.pose; });
    block([](const ViewRecord& v) { return v.odometry; });
    block([&](const ViewRecord& v) { return v.truth ? *v.truth : v.pose; });
    if (room) {
      // the merged model under the cut, in its colours (at most ~80k points): the
      // path is drawn in the room it was taken in
      const double cut = top_down_cut(r);
      const Eigen::Vector3d u = r.up.normalized();
      const size_t step = std::max<size_t>(1, r.model->size() / 80000);
      for (size_t i = 0; i < r.model->size(); i += step) {
        const auto& q = r.model->points[i];
        if (!is_finite(q)) continue;
        const Eigen::Vector3d x = q.getVector3fMap().cast<double>();
        if (x.dot(u) > cut) continue;
        out << x.dot(e1) << ' ' << x.dot(e2) << ' ' << ((int{q.r} << 16) | (int{q.g} << 8) | int{q.b}) << '\n';
      }
      out << "\n\n";
    }
  }
  {
    const std::string f = "f = '" + (dir / "trajectory_plot.dat").string() + "'\n";
    std::ostringstream paths;
    paths << " f index 1 using 1:2:3:4 with vectors nohead lc rgb '#999999' title 'odometry',"
          << " f index 1 using 1:2 with linespoints pt 7 ps 0.5 lc rgb '#999999' notitle,"
          << " f index 0 using 1:2:3:4 with vectors nohead lw 2 lc rgb '#d62728' title 'estimated',"
          << " f index 0 using 1:2 with linespoints pt 7 ps 0.6 lc rgb '#d62728' notitle";
    if (r.metrics)
      paths << ", f index 2 using 1:2:3:4 with vectors nohead lw 1 dt 2 lc rgb '#1f77b4' title 'ground truth',"
            << " f index 2 using 1:2 with points pt 6 ps 1 lc rgb '#1f77b4' notitle";
    // the zoomed panel: a square around the camera positions and their 25 cm
    // viewing segments (gnuplot's own ranges collapse for a straight path)
    double x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18;
    for (const auto& v : r.views)
      for (const Eigen::Isometry3d* T : {&v.pose, &v.odometry}) {
        for (double a : {0.0, 0.25}) {
          const Eigen::Vector3d p = T->translation() + a * T->linear().col(2);
          x0 = std::min(x0, p.dot(e1));
          x1 = std::max(x1, p.dot(e1));
          y0 = std::min(y0, p.dot(e2));
          y1 = std::max(y1, p.dot(e2));
        }
      }
    const double half = 0.55 * std::max({x1 - x0, y1 - y0, 0.1}), cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
    std::ostringstream zoom;
    zoom << "set xrange [" << cx - half << ":" << cx + half << "]\nset yrange [" << cy - half << ":" << cy + half
         << "]\n";
    auto gp = open_out(dir / "trajectory.gp");
    gp << "set terminal pngcairo size " << (room ? 1600 : 900) << ",800 noenhanced\n"
       << "set output '" << (dir / "trajectory.png").string() << "'\n" << f;
    if (room) {
      // left: the path in the room (model top-down); right: the path alone, zoomed
      gp << "set multiplot layout 1,2\n"
         << "set title 'Trajectory in the merged model, top-down'\n"
         << "set size ratio -1\nset grid\nset xlabel 'm'\nset ylabel 'm'\nset key outside bottom center horizontal\n"
         << "plot f index 3 using 1:2:3 with points pt 5 ps 0.12 lc rgb variable notitle," << paths.str() << "\n"
         << "set title 'Trajectory alone (position + viewing direction, 25 cm)'\n"
         << zoom.str() << "plot" << paths.str() << "\n"
         << "unset multiplot\n";
    } else {
      gp << "set title 'Trajectory, top-down (position + viewing direction, 25 cm)'\n"
         << "set size ratio -1\nset grid\nset xlabel 'm'\nset ylabel 'm'\nset key outside bottom center horizontal\n"
         << "plot" << paths.str() << "\n";
    }
  }
  const std::string cmd = "gnuplot '" + (dir / "trajectory.gp").string() + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) spdlog::warn("gnuplot failed: trajectory.png not written");
}

// libpng reports errors by longjmp: no object with a destructor lives in this frame.
bool write_png_rgb(const char* path, const uint8_t* rgb, int w, int h) {
  FILE* f = std::fopen(path, "wb");
  if (!f) return false;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info || setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    std::fclose(f);
    return false;
  }
  png_init_io(png, f);
  png_set_IHDR(png, info, static_cast<png_uint_32>(w), static_cast<png_uint_32>(h), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int y = 0; y < h; ++y) png_write_row(png, const_cast<png_bytep>(rgb + static_cast<size_t>(y) * w * 3));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return std::fclose(f) == 0;
}

// poses.json: a record per view
json poses_json(const SequenceResult& r) {
  json poses = json::array();
  for (const auto& v : r.views) {
    json j = {{"index", v.index},       {"id", v.id},
              {"timestamp", v.timestamp}, {"T_world_frame", matrix_json(v.pose.matrix())},
              {"T_world_frame_odometry", matrix_json(v.odometry.matrix())},
              {"registered", v.registered}, {"fitness", v.fitness},
              {"inlier_rmse", v.inlier_rmse}, {"free_space_violation", v.free_space_violation},
              {"points", v.points},
              {"keyframe", v.keyframe},     {"seconds", v.seconds},
              {"cpu_seconds", v.cpu_seconds}, {"coarse_fallback", v.coarse_fallback},
              {"degenerate", v.degenerate},
              {"coarse_vs_guess_m", v.coarse_vs_guess_m}, {"coarse_vs_guess_deg", v.coarse_vs_guess_deg},
              {"stage_seconds", {{"preprocess", v.preprocess_s}, {"detect", v.detect_s}, {"describe", v.describe_s}, {"align", v.align_s},
                                 {"refine", v.refine_s}, {"loop_closure", v.loop_seconds}, {"source", v.source_s}}}};
    if (!v.reason.empty()) j["reason"] = v.reason;
    if (v.truth) j["T_world_frame_truth"] = matrix_json(v.truth->matrix());
    poses.push_back(j);
  }
  return json({{"views", poses}});
}

// pose_graph.json: the edges, the loop candidates and the optimisation
json pose_graph_json(const SequenceResult& r) {
  json edges = json::array();
  for (const auto& e : r.edges)
    edges.push_back({{"target", e.target},
                     {"source", e.source},
                     {"kind", e.kind == EdgeKind::Loop ? "loop" : "odometry"},
                     {"T_target_source", matrix_json(e.T_target_source.matrix())},
                     {"information", matrix6_json(e.information)},
                     {"strength", e.strength},
                     {"robust", e.robust},
                     {"active", e.active},
                     {"residual", e.residual},
                     {"weight", e.weight},
                     {"note", e.note}});
  json candidates = json::array();
  for (const auto& c : r.loop_candidates)
    candidates.push_back({{"target", c.target},
                          {"source", c.source},
                          {"overlap", c.overlap},
                          {"accepted", c.accepted},
                          {"reason", c.reason},
                          {"fitness", c.fitness},
                          {"inlier_rmse", c.inlier_rmse},
                          {"free_space_violation", c.free_space_violation},
                          {"rotation_vs_odometry_deg", c.rotation_vs_odometry_deg},
                          {"translation_vs_odometry_m", c.translation_vs_odometry_m}});
  json graph = {{"nodes", r.views.size()}, {"edges", edges}, {"loop_candidates", candidates}};
  if (r.graph)
    graph["optimisation"] = {{"iterations", r.graph->iterations}, {"initial_cost", r.graph->initial_cost},
                             {"final_cost", r.graph->final_cost},  {"pruned", r.graph->pruned},
                             {"converged", r.graph->converged},    {"report", r.graph->report}};
  return graph;
}

// metrics.json: counts, timings per view and stage, trajectory metrics
json sequence_metrics_json(const SequenceResult& r, const SequenceOutputInfo& info) {
  size_t accepted = 0, loops_active = 0;
  for (const auto& c : r.loop_candidates) accepted += c.accepted;
  for (const auto& e : r.edges) loops_active += e.kind == EdgeKind::Loop && e.active;
  json m = {{"pipeline", info.pipeline},
            {"data", info.data},
            {"views", r.views.size()},
            {"failures", r.failures},
            {"coarse_fallbacks", r.coarse_fallbacks},
            {"degenerate_views", r.degenerate_views},
            {"keyframes", r.keyframes},
            {"resolution_m", r.resolution}, {"coarse_resolution_m", r.coarse_resolution},
            {"loop_candidates", r.loop_candidates.size()},
            {"loop_accepted", accepted},
            {"loop_edges_in_graph", loops_active},
            {"model_points", r.model ? r.model->size() : 0},
            {"up", {r.up.x(), r.up.y(), r.up.z()}},
            {"up_from", r.up_source},
            {"seconds", r.seconds}};
  if (!info.config_json.empty()) m["config"] = json::parse(info.config_json, nullptr, false);
  json failed = json::array();
  std::vector<double> per_view;
  double total = 0, loop_total = 0, cpu_total = 0, loop_cpu_total = 0;
  for (const auto& v : r.views) {
    cpu_total += v.cpu_seconds;
    loop_cpu_total += v.loop_cpu_seconds;
    per_view.push_back(v.seconds);
    total += v.seconds;
    loop_total += v.loop_seconds;
    if (!v.registered) failed.push_back({{"index", v.index}, {"id", v.id}, {"reason", v.reason}});
  }
  m["failed_views"] = failed;
  m["seconds_per_view"] = per_view;
  m["mean_seconds_per_view"] = total / static_cast<double>(r.views.size());
  m["mean_cpu_seconds_per_view"] = cpu_total / static_cast<double>(r.views.size());
  m["mean_loop_seconds_per_view"] = loop_total / static_cast<double>(r.views.size());
  m["mean_loop_cpu_seconds_per_view"] = loop_cpu_total / static_cast<double>(r.views.size());
  {
    double pre = 0, det = 0, desc = 0, align = 0, refine = 0, src = 0;
    for (const auto& v : r.views) {
      src += v.source_s;
      pre += v.preprocess_s;
      det += v.detect_s;
      desc += v.describe_s;
      align += v.align_s;
      refine += v.refine_s;
    }
    const double n = static_cast<double>(r.views.size());
    m["mean_stage_seconds_per_view"] = {{"preprocess", pre / n}, {"detect", det / n}, {"describe", desc / n}, {"align", align / n},
                                        {"refine", refine / n}, {"loop_closure", loop_total / n}, {"source", src / n},
                                        // negative when the next view was prepared ahead (stages overlap)
                                        {"other", (total - pre - det - desc - align - refine - loop_total - src) / n}};
  }
  if (r.metrics) {
    m["ground_truth"] = true;
    m["metrics"] = metrics_json(*r.metrics);
    m["odometry_metrics"] = metrics_json(*r.odometry_metrics);
  } else {
    m["ground_truth"] = false;
  }
  return m;
}


}  // namespace

void render_top_down_png(const Cloud& cloud, const Eigen::Vector3d& up, double max_height, const std::string& path,
                         int max_pixels, const std::string& caption) {
  const auto [e1, e2] = plane_axes(up);
  const Eigen::Vector3d u = up.normalized();
  double x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18, h0 = 1e18, h1 = -1e18;
  std::vector<Eigen::Vector3d> pts;  // (plane x, plane y, height)
  std::vector<std::array<uint8_t, 3>> rgb;
  for (const auto& p : cloud.points) {
    if (!is_finite(p)) continue;
    const Eigen::Vector3d x = p.getVector3fMap().cast<double>();
    const double h = x.dot(u);
    if (h > max_height) continue;
    pts.emplace_back(x.dot(e1), x.dot(e2), h);
    rgb.push_back({p.r, p.g, p.b});
    x0 = std::min(x0, pts.back().x());
    x1 = std::max(x1, pts.back().x());
    y0 = std::min(y0, pts.back().y());
    y1 = std::max(y1, pts.back().y());
    h0 = std::min(h0, h);
    h1 = std::max(h1, h);
  }
  if (pts.empty()) throw RuntimeError("nothing to render in " + path + ": no point below the height cut");
  const double extent = std::max({x1 - x0, y1 - y0, 1e-3});
  const double px = extent / max_pixels;
  const int w = std::max(1, static_cast<int>((x1 - x0) / px) + 1), hgt = std::max(1, static_cast<int>((y1 - y0) / px) + 1);
  std::vector<uint8_t> img(static_cast<size_t>(w) * hgt * 3, 255);
  std::vector<double> zbuf(static_cast<size_t>(w) * hgt, -1e18);
  // splat: a square a little wider than the 1 cm model voxel, so surfaces close
  const int rad = std::max(1, static_cast<int>(std::ceil(0.006 / px)) + 1);
  for (size_t i = 0; i < pts.size(); ++i) {
    const int cx = static_cast<int>((pts[i].x() - x0) / px);
    const int cy = hgt - 1 - static_cast<int>((pts[i].y() - y0) / px);
    // the top-most point wins; lower surfaces are shaded darker so height reads
    const double shade = 0.55 + 0.45 * (h1 > h0 ? (pts[i].z() - h0) / (h1 - h0) : 1.0);
    for (int dy = -rad + 1; dy < rad; ++dy)
      for (int dx = -rad + 1; dx < rad; ++dx) {
        const int xx = cx + dx, yy = cy + dy;
        if (xx < 0 || yy < 0 || xx >= w || yy >= hgt) continue;
        const size_t k = static_cast<size_t>(yy) * w + xx;
        if (zbuf[k] >= pts[i].z()) continue;
        zbuf[k] = pts[i].z();
        for (int c = 0; c < 3; ++c) img[3 * k + c] = static_cast<uint8_t>(std::min(255.0, rgb[i][c] * shade));
      }
  }
  const int rows = caption.empty() ? hgt : add_caption(img, w, hgt, caption);
  if (!write_png_rgb(path.c_str(), img.data(), w, rows)) throw RuntimeError("cannot write " + path);
}

void write_sequence_outputs(const SequenceResult& r, const std::string& dir_name, const SequenceOutputInfo& info) {
  const fs::path dir(dir_name);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir, ec)) throw InputError("cannot create the output directory", "give a writable -o DIR", {dir_name});
  write_tum(r, dir / "trajectory.tum");
  write_log(r, dir / "trajectory.log");

  open_out(dir / "poses.json") << poses_json(r).dump(2) << "\n";
  open_out(dir / "pose_graph.json") << pose_graph_json(r).dump(2) << "\n";

  if (r.model && !r.model->empty()) save_cloud((dir / "model.ply").string(), *r.model);

  open_out(dir / "metrics.json") << sequence_metrics_json(r, info).dump(2) << "\n";

  write_trajectory_png(r, dir);
  if (r.model && !r.model->empty()) {
    render_top_down_png(*r.model, r.up, top_down_cut(r), (dir / "model_top.png").string(), 1000, up_caption(r));
  }
}

}  // namespace reglab
