#include "reglab/support/detectors.hpp"

#include <algorithm>
#include <cmath>

#include "reglab/nearest.hpp"
#include "reglab/support/support.hpp"

namespace reglab::support {

Snapped snap_to_cloud(const Cloud& cloud, const std::vector<Eigen::Vector3f>& positions,
                      const std::vector<float>& scores, SnapTie tie, double max_distance,
                      const std::vector<int>& fallback, int threads) {
  Snapped out;
  if (positions.empty()) return out;
  const NearestNeighbours tree(cloud);
  // only finite queries go to the search; the others keep nn = -1
  std::vector<Eigen::Vector3f> queries;
  std::vector<size_t> asked;
  for (size_t k = 0; k < positions.size(); ++k)
    if (positions[k].allFinite()) {
      queries.push_back(positions[k]);
      asked.push_back(k);
    }
  std::vector<int> found;
  std::vector<float> found_d2;
  tree.nearest(queries, found, found_d2, threads);
  std::vector<int> nn(positions.size(), -1);
  std::vector<float> d2(positions.size(), 0.0f);
  for (size_t m = 0; m < asked.size(); ++m) {
    nn[asked[m]] = found[m];
    d2[asked[m]] = found_d2[m];
  }
  const double max_d2 = max_distance * max_distance;
  std::vector<std::pair<int, float>> hits;
  hits.reserve(positions.size());
  for (size_t k = 0; k < positions.size(); ++k) {
    int idx = nn[k];
    if (idx >= 0 && max_distance > 0 && d2[k] > max_d2) idx = -1;
    if (idx < 0 && k < fallback.size()) idx = fallback[k];
    if (idx < 0 || static_cast<size_t>(idx) >= cloud.size()) continue;
    hits.emplace_back(idx, k < scores.size() ? scores[k] : 0.0f);
  }
  std::sort(hits.begin(), hits.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [idx, score] : hits) {
    if (!out.index.empty() && out.index.back() == idx) {
      float& kept = out.score.back();
      kept = tie == SnapTie::MaxScore ? std::max(kept, score) : std::min(kept, score);
      continue;
    }
    out.index.push_back(idx);
    out.score.push_back(score);
  }
  return out;
}

Cloud::ConstPtr with_curvature(const Cloud::ConstPtr& cloud, double radius, int threads, const std::string& plugin) {
  float max_curvature = 0;
  for (const auto& q : *cloud)
    if (std::isfinite(q.curvature)) max_curvature = std::max(max_curvature, q.curvature);
  if (max_curvature > 0) return cloud;
  warn_once(plugin + ".curvature", plugin + ": the cloud's normals carry no curvature: re-estimating normals (radius " +
                                       std::to_string(radius) + " m)");
  auto c = std::make_shared<Cloud>(*cloud);
  estimate_normals(*c, radius, 0, threads);
  return c;
}

float quantile(std::vector<float> values, double q) {
  if (values.empty()) return 0.0f;
  const auto k = static_cast<size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

}  // namespace reglab::support
