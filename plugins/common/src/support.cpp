#include "reglab/support/support.hpp"

#include "reglab/threads.hpp"

#include <pcl/features/normal_3d.h>

#include "reglab/nearest.hpp"
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <set>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace reglab::support {

int threads(long long requested) {
#ifdef _OPENMP
  return requested > 0 ? static_cast<int>(requested) : reglab::thread_budget();
#else
  (void)requested;
  return 1;
#endif
}

void warn_once(const std::string& key, const std::string& message) {
  static std::mutex mutex;
  static std::set<std::string> seen;
  std::lock_guard<std::mutex> lock(mutex);
  if (seen.insert(key).second) spdlog::warn("{}", message);
}

Frame with_filtered_cloud(const Frame& frame, Cloud::Ptr filtered) {
  filtered->sensor_origin_ = frame.cloud->sensor_origin_;
  filtered->sensor_orientation_ = frame.cloud->sensor_orientation_;
  Frame f = frame;
  f.cloud = std::move(filtered);
  return f;
}

double length_m(const Params& p, const std::string& name, const Frame& frame, const std::string& plugin) {
  return length_m(p.length(name), name, frame, plugin);
}

double length_m(const Length& l, const std::string& name, const Frame& frame, const std::string& plugin) {
  const double res = cloud_resolution(frame);
  const double m = l.metres(res);
  if (res > 0 && m > 0 && m < res)
    warn_once(plugin + "." + name,
              plugin + ": " + name + " = " + std::to_string(m) + " m is below the cloud resolution (" +
                  std::to_string(res) + " m); few or no neighbours will be found. Use at least 1res, e.g. " + name +
                  ": 5res");
  return m;
}

void estimate_normals(Cloud& cloud, double radius, int knn, int nthreads) {
  // PCL's NormalEstimationOMP (the same neighbourhoods, nearest first, and the same
  // pcl::computePointNormal and viewpoint flip), with the neighbour searches batched:
  // its per-point pcl::KdTreeFLANN query opens a FLANN OpenMP region per point, a
  // futex system call each, about 60 % of this filter's time on a 148k-point Kinect
  // frame (measured with perf on the room pan). A radius neighbourhood becomes its
  // normal as the search finds it (NearestNeighbours::visit_neighbours), never
  // stored: storing the lists took as long as finding them. Every point's result
  // depends on its own neighbourhood only, so the thread count does not change it.
  const NearestNeighbours index(cloud);
  const Eigen::Vector4f o = cloud.sensor_origin_;
  constexpr float nan = std::numeric_limits<float>::quiet_NaN();
  std::vector<int> finite;
  finite.reserve(cloud.size());
  for (size_t i = 0; i < cloud.size(); ++i)
    if (is_finite(cloud[i])) finite.push_back(static_cast<int>(i));
  std::vector<Eigen::Vector4f> result(cloud.size(), Eigen::Vector4f::Constant(nan));  // normal, curvature
  const auto normal_of = [&](size_t i, const pcl::Indices& list) {
    Eigen::Vector4f n;
    float curvature = nan;
    if (list.empty() || !pcl::computePointNormal(cloud, list, n, curvature)) return;
    pcl::flipNormalTowardsViewpoint(cloud[i], o.x(), o.y(), o.z(), n[0], n[1], n[2]);
    result[i] = Eigen::Vector4f(n[0], n[1], n[2], curvature);
  };
  std::vector<Eigen::Vector3f> queries(finite.size());
  for (size_t j = 0; j < finite.size(); ++j) queries[j] = cloud[static_cast<size_t>(finite[j])].getVector3fMap();
  if (knn > 0) {
    // k nearest: FLANN's k-d tree, in blocks that bound the lists' memory
    const size_t block = 16384;
    std::vector<Eigen::Vector3f> part;
    for (size_t start = 0; start < finite.size(); start += block) {
      const size_t len = std::min(block, finite.size() - start);
      part.assign(queries.begin() + static_cast<std::ptrdiff_t>(start),
                  queries.begin() + static_cast<std::ptrdiff_t>(start + len));
      const auto nn = index.neighbours(part, 0, knn, nthreads);
#pragma omp parallel for num_threads(nthreads) schedule(static)
      for (long j = 0; j < static_cast<long>(len); ++j)
        normal_of(static_cast<size_t>(finite[start + static_cast<size_t>(j)]), nn[static_cast<size_t>(j)]);
    }
  } else {
    // the radius as a float, as PCL passes it
    index.visit_neighbours(queries, static_cast<float>(radius), nthreads, true, [&](size_t j, const Neighbourhood& nb) {
      thread_local pcl::Indices list;  // PCL takes its indices as a vector
      list.assign(nb.begin(), nb.end());
      normal_of(static_cast<size_t>(finite[j]), list);
    });
  }
  for (size_t i = 0; i < cloud.size(); ++i) {
    cloud[i].normal_x = result[i][0];
    cloud[i].normal_y = result[i][1];
    cloud[i].normal_z = result[i][2];
    cloud[i].curvature = result[i][3];
  }
}

Cloud::ConstPtr with_normals(const Frame& frame, const std::string& plugin) {
  if (has_normals(*frame.cloud)) return frame.cloud;
  warn_once(plugin + ".normals",
            plugin + " needs normals and the cloud has none: estimating them (radius 3res). Add `- normals: "
                     "{radius: 3res}` to `preprocess` to choose how.");
  auto cloud = std::make_shared<Cloud>(*frame.cloud);
  estimate_normals(*cloud, 3 * cloud_resolution(frame), 0, threads(0));
  return cloud;
}

FiniteView finite_view(const Frame& frame) {
  FiniteView v;
  v.cloud = std::make_shared<Cloud>();
  const Cloud& c = *frame.cloud;
  v.cloud->reserve(c.size());
  v.original.reserve(c.size());
  for (size_t i = 0; i < c.size(); ++i)
    if (is_finite(c[i])) {
      v.cloud->push_back(c[i]);
      v.original.push_back(static_cast<int>(i));
    }
  v.cloud->width = static_cast<uint32_t>(v.cloud->size());
  v.cloud->height = 1;
  v.cloud->is_dense = true;
  v.cloud->sensor_origin_ = c.sensor_origin_;
  v.cloud->sensor_orientation_ = c.sensor_orientation_;
  return v;
}

Cloud::Ptr surface_with_normals(const Frame& frame, const std::string& plugin) {
  const auto cloud = with_normals(frame, plugin);
  auto surface = std::make_shared<Cloud>();
  surface->reserve(cloud->size());
  for (const auto& q : *cloud)
    if (is_finite(q) && std::isfinite(q.normal_x) && std::isfinite(q.normal_y) && std::isfinite(q.normal_z))
      surface->push_back(q);
  surface->width = static_cast<uint32_t>(surface->size());
  surface->height = 1;
  surface->is_dense = true;
  surface->sensor_origin_ = cloud->sensor_origin_;
  surface->sensor_orientation_ = cloud->sensor_orientation_;
  return surface;
}

Frame frame_with_normals(const Frame& frame, double normal_radius, int nthreads, const std::string& plugin) {
  Frame f = frame;
  if (normal_radius > 0) {
    auto c = std::make_shared<Cloud>(*frame.cloud);
    estimate_normals(*c, normal_radius, 0, nthreads);
    f.cloud = c;
  } else {
    f.cloud = with_normals(frame, plugin);
  }
  return f;
}

Cloud::Ptr keypoint_cloud(const Keypoints& kp) {
  auto c = std::make_shared<Cloud>();
  c->reserve(kp.size());
  for (const auto& pos : kp.positions) {
    Point q;
    q.getVector3fMap() = pos;
    c->push_back(q);
  }
  c->width = static_cast<uint32_t>(c->size());
  c->height = 1;
  return c;
}

Keypoints keypoints_from_indices(const Frame& frame, const std::vector<int>& indices, const std::vector<float>& scores) {
  // Sorted by index and deduplicated: parallel detectors emit key points in a
  // thread-dependent order, and the order feeds the aligner's random sampling.
  std::vector<std::pair<int, float>> sorted;
  const Cloud& cloud = *frame.cloud;
  for (size_t n = 0; n < indices.size(); ++n) {
    const int i = indices[n];
    if (i < 0 || static_cast<size_t>(i) >= cloud.size() || !is_finite(cloud[static_cast<size_t>(i)])) continue;
    const float score = n < scores.size() && std::isfinite(scores[n]) ? scores[n] : 0.0f;
    sorted.emplace_back(i, score);
  }
  std::sort(sorted.begin(), sorted.end());
  Keypoints kp;
  for (const auto& [i, score] : sorted) {
    if (!kp.indices.empty() && kp.indices.back() == i) continue;
    kp.indices.push_back(i);
    kp.positions.push_back(cloud[static_cast<size_t>(i)].getVector3fMap());
    kp.scores.push_back(score);
  }
  return kp;
}

void require_points(const Frame& frame, size_t min_points, const std::string& plugin) {
  if (!frame.cloud || frame.cloud->empty())
    throw InputError(plugin + ": frame '" + frame.id + "' has no points", "give a non-empty cloud");
  // counts only up to min_points: a camera frame's 307 thousand pixels are read
  // once more only when they are too few
  size_t n = 0;
  for (const Point& p : *frame.cloud)
    if (is_finite(p) && ++n >= min_points) return;
  if (n < min_points)
    throw InputError(plugin + ": frame '" + frame.id + "' has " + std::to_string(n) + " finite points, at least " +
                         std::to_string(min_points) + " are needed",
                     "check the input cloud and the preprocessing filters");
}

}  // namespace reglab::support
