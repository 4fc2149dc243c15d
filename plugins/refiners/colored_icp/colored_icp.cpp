// Coloured ICP (Park, Zhou, Koltun, "Colored Point Cloud Registration
// Revisited", ICCV 2017): the joint objective
//   E = (1 - lambda) E_C + lambda E_G,
// E_G = sum ((T p - q) . n_q)^2 (point-to-plane) and
// E_C = sum (C_q(f(T p)) - C(p))^2, where C(p) is the source point's intensity,
// f projects onto the tangent plane of q and C_q(u) = C(q) + d_q . (u - q) is the
// target's intensity continued linearly along that plane. The gradient d_q (the
// paper's eq. 10) is fitted once per registration in prepare(), by least
// squares over q's nearest neighbours projected onto its tangent plane, in a
// tangent basis (so d_q . n_q = 0 exactly). Because d_q lies in the plane,
// C_q(f(T p)) = C(q) + d_q . (T p - q): linearised for a left perturbation
// x = (w, t) about the loop's reference point, the photometric row is
// [p x d_q ; d_q] beside point-to-plane's [p x n_q ; n_q], each weighted as E
// weighs it, over the loop's shared 6x6 solve (Gauss-Newton, the paper's 4.2).
//
// The robust kernel weighs a pair by its point-to-plane distance (metres, as for
// every refiner) and applies that weight to both terms.
//
// The photometric term constrains motions geometry does not (a slide along a
// textured wall): add_constraint_rows() hands the final pairs' photometric rows,
// scaled by sqrt((1 - lambda) / lambda) against the unit-normal geometric rows,
// to the information matrix and the degeneracy check.
//
// Coarse to fine (the schedule of Open3D's coloured-ICP tutorial, 4, 2 and 1 cm):
// with `scales` = S > 1 the loop first runs on voxel-grid copies of both frames
// at leaves 2^(S-1), ..., 2 times the pair's resolution (normals: each cell's
// mean of the frame's own, estimated at twice the leaf only for a frame without
// them; lengths in `res` resolved against the leaf), each from the one before,
// then on the frames as given. Only the last is judged (fitness floor,
// degeneracy, probe): the coarse ones are a way to get there.
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "reglab/nearest.hpp"
#include "reglab/support/icp_refiner.hpp"
#include "reglab/support/support.hpp"

namespace {

using Vec3 = Eigen::Vector3d;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using reglab::support::IcpAccumulator;
using reglab::support::IcpPair;

const char* const kName = "colored_icp";

double intensity(const reglab::Point& x) { return (x.r + x.g + x.b) / (3.0 * 255.0); }

// Dense ids for distinct keys, in order of first appearance: open addressing
// with linear probing over a power-of-two table at most half full. Replaces
// std::unordered_map for the per-point lookups of intensities() and coarse()
// (a node allocation per key: 4 % of three-scale coloured ICP on a room pair).
template <class Key>
class FirstSeen {
 public:
  explicit FirstSeen(size_t n) {
    while ((size_t{1} << bits_) < 2 * n + 2) ++bits_;
    slots_.assign(size_t{1} << bits_, -1);
    keys_.reserve(n);
  }
  // The id of `key` (hash: any 64-bit mix of it), and whether it is new.
  std::pair<int, bool> emplace(const Key& key, uint64_t hash) {
    const size_t mask = slots_.size() - 1;
    for (size_t h = (hash * 0x9e3779b97f4a7c15ULL) >> (64 - bits_);; h = (h + 1) & mask) {
      const int id = slots_[h];
      if (id < 0) {
        slots_[h] = static_cast<int>(keys_.size());
        keys_.push_back(key);
        return {slots_[h], true};
      }
      if (keys_[static_cast<size_t>(id)] == key) return {id, false};
    }
  }
  size_t size() const { return keys_.size(); }

 private:
  int bits_ = 1;
  std::vector<int> slots_;
  std::vector<Key> keys_;
};

// The intensity of every point, points at exactly one position sharing the
// mean of theirs: they are one surface sample seen twice (an edge two surfaces
// share, a merged cloud), and with colours of their own the photometric term
// would pull apart points the geometry says coincide (a cloud onto itself from
// the identity would move).
std::vector<double> intensities(const reglab::Cloud& cloud) {
  struct Key {
    uint32_t x, y, z;
    bool operator==(const Key& o) const { return x == o.x && y == o.y && z == o.z; }
  };
  auto bits = [](float v) {
    v += 0.0f;  // -0 and +0 are one position
    uint32_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
  };
  FirstSeen<Key> seen(cloud.size());
  std::vector<int> position(cloud.size());  // the id of each point's position
  std::vector<double> out(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Key k{bits(cloud[i].x), bits(cloud[i].y), bits(cloud[i].z)};
    position[i] = seen.emplace(k, (uint64_t{k.x} << 32 | k.y) ^ (uint64_t{k.z} * 0xc2b2ae3d27d4eb4fULL)).first;
    out[i] = intensity(cloud[i]);
  }
  if (seen.size() == cloud.size()) return out;  // no position twice
  std::vector<double> sum(seen.size(), 0.0);
  std::vector<int> n(seen.size(), 0);
  for (size_t i = 0; i < cloud.size(); ++i) {  // in point order, as the mean's bits depend on it
    sum[static_cast<size_t>(position[i])] += out[i];
    ++n[static_cast<size_t>(position[i])];
  }
  for (size_t i = 0; i < cloud.size(); ++i) {
    const auto id = static_cast<size_t>(position[i]);
    if (n[id] > 1) out[i] = sum[id] / n[id];
  }
  return out;
}

// The least-squares gradient of intensity on the tangent plane of point i from
// its neighbours; zero when fewer than three (Open3D's rule: four points with q)
// or when they do not span the plane. Two neighbours fit a gradient exactly, with
// nothing to average their noise: an isolated point at a depth edge with two
// neighbours a few millimetres off in another colour got gradients of 500-1600
// per metre (intensity 0-1) that outweighed the rest of the photometric term,
// and coloured ICP ended 23 mm off where Open3D's ends 0.7 mm off (the
// simulated room's views 1 -> 0, bench/beyond_refiners.py).
Vec3 tangent_gradient(const reglab::Cloud& cloud, const std::vector<double>& I, size_t i, const std::vector<int>& list,
                      const std::vector<float>& d2, double max_d2) {
  const reglab::Point& q = cloud[i];
  const Vec3 n = q.getNormalVector3fMap().cast<double>().normalized();
  // an orthonormal tangent basis: the axis least aligned with n, crossed with it
  const int axis = std::abs(n.x()) <= std::abs(n.y()) && std::abs(n.x()) <= std::abs(n.z()) ? 0
                   : std::abs(n.y()) <= std::abs(n.z())                                      ? 1
                                                                                             : 2;
  const Vec3 t1 = n.cross(Vec3::Unit(axis)).normalized(), t2 = n.cross(t1);
  const Vec3 pq = q.getVector3fMap().cast<double>();
  const double cq = I[i];
  Eigen::Matrix2d A = Eigen::Matrix2d::Zero();
  Eigen::Vector2d b = Eigen::Vector2d::Zero();
  int used = 0;
  for (size_t k = 0; k < list.size(); ++k) {
    if (static_cast<size_t>(list[k]) == i || d2[k] > max_d2) continue;
    const reglab::Point& x = cloud[static_cast<size_t>(list[k])];
    const Vec3 v = x.getVector3fMap().cast<double>() - pq;
    const Eigen::Vector2d u(v.dot(t1), v.dot(t2));
    A.noalias() += u * u.transpose();
    b += u * (I[static_cast<size_t>(list[k])] - cq);
    ++used;
  }
  // three neighbours at least, and not on one line through q (relative conditioning)
  const double trace = A.trace();
  if (used < 3 || !(A.determinant() > 1e-6 * trace * trace)) return Vec3::Zero();
  const Eigen::Vector2d g = A.ldlt().solve(b);
  const Vec3 d = g.x() * t1 + g.y() * t2;
  return d.allFinite() ? d : Vec3::Zero();
}

// The parameters, read once when the plugin is built (a misspelt name fails there).
struct Settings {
  reglab::support::IcpSettings icp;  // the shared ones
  double lambda;
  int neighbours;
  int scales;
  long stall;
  explicit Settings(const reglab::Params& p)
      : icp(p),
        lambda(p.real("lambda_geometric")),
        neighbours(static_cast<int>(p.integer("gradient_neighbours"))),
        scales(static_cast<int>(p.integer("scales"))),
        stall(p.integer("stall_iterations")) {}
  // the shared options of a registration on `f`, with this refiner's stall test
  reglab::support::IcpOptions options(const reglab::Frame& f) const {
    reglab::support::IcpOptions o = icp.options(f, kName);
    o.criteria.stall_iterations = stall;
    return o;
  }
};

class ColouredEstimator : public reglab::support::IcpEstimator {
 public:
  // `o`: the options of this registration (its max_correspondence_distance
  // resolved against the frames this estimator is prepared for).
  ColouredEstimator(const Settings& s, const reglab::support::IcpOptions& o)
      : lambda_(s.lambda),
        neighbours_(s.neighbours),
        radius_(2 * o.max_correspondence_distance),
        threads_(o.threads) {}

  const char* name() const override { return "coloured"; }
  bool needs_target_normals() const override { return true; }
  long min_pairs() const override { return 6; }

  // Intensities of both clouds; the gradients wait for prepare_targets().
  void prepare(const reglab::Cloud& source, const reglab::Cloud& target) override {
    IcpEstimator::prepare(source, target);
    source_intensity_ = intensities(source);
    target_intensity_ = intensities(target);
    gradient_.assign(target.size(), Vec3::Zero());
    ready_.assign(target.size(), 0);
    index_ = std::make_unique<reglab::NearestNeighbours>(target);
  }

  // The gradients of the target points paired for the first time, each from its
  // own nearest `gradient_neighbours` (q itself counted, as Open3D's max_nn)
  // within twice max_correspondence_distance (Open3D's neighbourhood): the same
  // whichever points are asked for together, and whatever the thread count. Only
  // paired points get one (on the simulated room pairs 10-50 % of the target lies
  // within 3 cm of the source).
  void prepare_targets(const std::vector<int>& targets) const override {
    std::vector<int> fresh;
    for (const int t : targets)
      if (t >= 0 && !ready_[static_cast<size_t>(t)]) ready_[static_cast<size_t>(t)] = 1, fresh.push_back(t);
    const size_t block = 16384;  // bounds the neighbour lists' memory
    std::vector<Eigen::Vector3f> queries;
    for (size_t start = 0; start < fresh.size(); start += block) {
      const size_t len = std::min(block, fresh.size() - start);
      queries.resize(len);
      for (size_t j = 0; j < len; ++j) queries[j] = target_cloud()[static_cast<size_t>(fresh[start + j])].getVector3fMap();
      std::vector<std::vector<float>> d2;
      const auto nn = index_->neighbours(queries, 0, neighbours_, threads_, &d2);  // q itself among them
#pragma omp parallel for num_threads(threads_) schedule(static)
      for (long j = 0; j < static_cast<long>(len); ++j) {
        const auto k = static_cast<size_t>(j);
        const auto i = static_cast<size_t>(fresh[start + k]);
        gradient_[i] = tangent_gradient(target_cloud(), target_intensity_, i, nn[k], d2[k], radius_ * radius_);
      }
    }
  }

  double residual(const IcpPair& pair) const override { return (pair.p - pair.q).dot(normal(pair)); }

  void add(const IcpPair& pair, double w, IcpAccumulator& a) const override {
    const Vec3 n = normal(pair);
    const Vec3 e = pair.p - pair.q;
    Vec6 J;
    J << pair.p.cross(n), n;
    a.add_normal_equations(J, e.dot(n), w * lambda_);
    const Vec3& d = gradient_[static_cast<size_t>(pair.target)];
    const double r = target_intensity_[static_cast<size_t>(pair.target)] + d.dot(e) -
                     source_intensity_[static_cast<size_t>(pair.source)];
    J << pair.p.cross(d), d;
    a.add_normal_equations(J, r, w * (1 - lambda_));
  }

  void add_constraint_rows(const IcpPair& pair, std::vector<Vec3>& directions) const override {
    const Vec3& d = gradient_[static_cast<size_t>(pair.target)];
    if (!d.isZero()) directions.push_back(std::sqrt((1 - lambda_) / lambda_) * d);
  }

 private:
  Vec3 normal(const IcpPair& pair) const { return normal_of(target_point(pair.target)); }

  double lambda_;
  int neighbours_;
  double radius_;
  int threads_;
  std::vector<double> source_intensity_, target_intensity_;
  std::unique_ptr<reglab::NearestNeighbours> index_;  // over the target, for the gradients
  // filled by prepare_targets() (between iterations, never while pairs are added)
  mutable std::vector<Vec3> gradient_;
  mutable std::vector<uint8_t> ready_;
};

// The voxel-grid copy of a frame at `leaf` (centroids of positions and colours,
// cells in order of first appearance), its resolution the leaf. Normals: the
// mean of the frame's own normals in each cell, renormalised (as the
// voxel_grid filter gives them), when the frame has normals; a cell whose
// normals are all missing or cancel (length of the sum below 1e-6 of their
// count) has none. Only a frame without normals gets them estimated, at twice
// the leaf (Open3D's tutorial estimates them at every scale): that estimate was
// a fifth of three-scale coloured ICP's time on the simulated room pairs, and the
// fine normals are the better evidence of the surface the coarse cells sample.
reglab::Frame coarse(const reglab::Frame& f, double leaf, int threads) {
  struct Cell {
    Vec3 sum = Vec3::Zero(), rgb = Vec3::Zero(), normal = Vec3::Zero();
    double curvature = 0;
    long n = 0, normals = 0;
  };
  const bool given = reglab::has_normals(*f.cloud);
  FirstSeen<long long> slot(f.cloud->size());
  std::vector<Cell> cells;
  auto cell = [&](float v) { return static_cast<long long>(std::floor(static_cast<double>(v) / leaf)); };
  for (const auto& p : *f.cloud) {
    if (!reglab::is_finite(p)) continue;
    // 21 bits per axis: distinct cells within 1e6 leaves of the origin (40 km at 4 cm)
    const long long key = ((cell(p.x) & 0x1fffff) << 42) | ((cell(p.y) & 0x1fffff) << 21) | (cell(p.z) & 0x1fffff);
    const auto [id, fresh] = slot.emplace(key, static_cast<uint64_t>(key));
    if (fresh) cells.emplace_back();
    Cell& c = cells[static_cast<size_t>(id)];
    c.sum += p.getVector3fMap().cast<double>();
    c.rgb += Vec3(p.r, p.g, p.b);
    ++c.n;
    if (given && p.getNormalVector3fMap().allFinite()) {
      c.normal += p.getNormalVector3fMap().cast<double>();
      c.curvature += std::isfinite(p.curvature) ? p.curvature : 0.0;
      ++c.normals;
    }
  }
  auto out = std::make_shared<reglab::Cloud>();
  out->sensor_origin_ = f.cloud->sensor_origin_;
  out->sensor_orientation_ = f.cloud->sensor_orientation_;
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  for (const Cell& c : cells) {
    reglab::Point p;
    const Vec3 x = c.sum / static_cast<double>(c.n), rgb = c.rgb / static_cast<double>(c.n);
    p.x = static_cast<float>(x.x()), p.y = static_cast<float>(x.y()), p.z = static_cast<float>(x.z());
    p.r = static_cast<uint8_t>(std::lround(rgb.x()));
    p.g = static_cast<uint8_t>(std::lround(rgb.y()));
    p.b = static_cast<uint8_t>(std::lround(rgb.z()));
    if (given) {
      const double length = c.normal.norm();
      const bool has = c.normals > 0 && length > 1e-6 * static_cast<double>(c.normals);
      if (has) {
        p.getNormalVector3fMap() = (c.normal / length).cast<float>();
        p.curvature = static_cast<float>(c.curvature / static_cast<double>(c.normals));
      } else {
        p.normal_x = p.normal_y = p.normal_z = p.curvature = kNaN;
      }
    }
    out->push_back(p);
  }
  out->width = static_cast<uint32_t>(out->size());
  out->height = 1;
  if (!given && out->size() >= 3) reglab::support::estimate_normals(*out, 2 * leaf, 0, threads);
  reglab::Frame c = f;
  c.cloud = out;
  c.resolution = leaf;
  return c;
}

void require_colour(const reglab::Frame& f) {
  if (!reglab::has_colour(*f.cloud))
    throw reglab::InputError(std::string(kName) + ": frame '" + f.id +
                                 "' has no colour (every point is black): coloured ICP needs the intensities",
                             "use icp_point_to_plane or gicp for clouds without colour, or a source that gives colour");
}

class ColouredIcp : public reglab::Refiner {
 public:
  explicit ColouredIcp(const reglab::Params& p) : s_(p) {}

  reglab::RefineResult refine(const reglab::Frame& source, const reglab::Frame& target,
                              const Eigen::Isometry3d& T_init) const override {
    reglab::support::require_points(source, 1, kName);
    reglab::support::require_points(target, 1, kName);
    require_colour(source);
    require_colour(target);
    const int scales = s_.scales;
    const int threads = reglab::support::threads(s_.icp.threads);
    const double res = reglab::cloud_resolution(source);
    Eigen::Isometry3d T = T_init;
    int iterations = 0;
    std::vector<double> rmse;
    for (int level = scales - 1; level >= 1 && res > 0; --level) {
      const double leaf = std::ldexp(res, level);
      const reglab::Frame s = coarse(source, leaf, threads), t = coarse(target, leaf, threads);
      reglab::support::IcpOptions o = s_.options(s);
      o.min_fitness = 0;  // the coarse scales are a way to the fine one: only that one is judged
      o.degeneracy_threshold = 0;
      const reglab::RefineResult r = run(s, t, T, o);
      iterations += r.iterations;
      rmse.insert(rmse.end(), r.rmse_per_iteration.begin(), r.rmse_per_iteration.end());
      spdlog::debug("{}: scale {} (leaf {:.4f} m): {} iterations, {}", kName, level, leaf, r.iterations,
                    r.reason.empty() ? "done" : r.reason);
      if (r.reason.empty()) T = r.T_target_source;
    }
    reglab::RefineResult r = run(source, target, T, s_.options(source));
    r.iterations += iterations;
    rmse.insert(rmse.end(), r.rmse_per_iteration.begin(), r.rmse_per_iteration.end());
    r.rmse_per_iteration = std::move(rmse);
    return r;
  }

  std::optional<double> correspondence_distance_m(double resolution) const override {
    return s_.icp.max_correspondence_distance.metres(resolution);
  }

 private:
  reglab::RefineResult run(const reglab::Frame& s, const reglab::Frame& t, const Eigen::Isometry3d& start,
                           const reglab::support::IcpOptions& o) const {
    ColouredEstimator estimator(s_, o);
    return reglab::support::run_icp(s, t, start, estimator, o, kName);
  }

  Settings s_;
};

}  // namespace

REGLAB_PLUGIN(
    ColouredIcp, kName, "1.0.0", "Coloured ICP, joint photometric and geometric objective (Park, Zhou, Koltun 2017)",
    reglab::support::icp_param_table(reglab::ParamTable{
        reglab::p_double("lambda_geometric", 0.968, 1e-3, 1.0,
                         "weight of the geometric (point-to-plane) term, 1 - this the photometric term's (Open3D's "
                         "default)"),
        reglab::p_int("gradient_neighbours", 30, 4, 200,
                      "nearest neighbours, the point itself counted (Open3D's max_nn), within twice "
                      "max_correspondence_distance that a target point's colour gradient is fitted on (no gradient "
                      "with fewer than 4)"),
        reglab::p_int("scales", 3, 1, 6,
                      "coarse-to-fine levels: voxel copies at 2^(scales-1), ..., 2 res before the frames as given (1 = "
                      "the frames only)"),
        reglab::p_int("stall_iterations", 3, 0, 100000,
                      "stop a scale when this many iterations in a row have not lowered the RMSE below its least by "
                      "more than relative_rmse (the photometric term makes the estimate cycle; 0 = off)")}))
