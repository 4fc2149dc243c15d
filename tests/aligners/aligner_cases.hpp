#pragma once
// Test data for the correspondence aligners (fgr, gnc_tls): synthetic key point
// sets whose descriptors make correspondence i <-> i the mutual nearest neighbour
// (one-hot-like random codes), with a chosen share of outliers whose target point
// is anywhere in the scene; and FPFH features on simulated partial-overlap views,
// as the default pipeline's coarse stages compute them.
#include <random>

#include "../refiners/views.hpp"
#include "reglab/metrics.hpp"
#include "reglab/synthetic.hpp"

namespace reglab::test {

struct Features {
  Frame frame;
  Keypoints keys;
  Descriptors desc;
  FeatureSet set() const { return {&frame, &keys, &desc}; }
};

struct SyntheticCase {
  Features source, target;
  Eigen::Isometry3d truth;
  std::vector<bool> inlier;  // per correspondence i <-> i
};

// `n` key points on the generated room; correspondence i's target is the truth
// applied to it plus uniform noise of +-`noise` m per axis, except for a share
// `outliers` whose target is a uniform random point of the room's bounding box.
inline SyntheticCase synthetic_case(size_t n, double outliers, double noise, uint64_t seed) {
  SyntheticCase c;
  c.truth = make_transform(35, Eigen::Vector3d(1, 2, 0.5).normalized(), Eigen::Vector3d(0.4, -0.3, 0.2));
  const Cloud::Ptr cloud = make_synthetic_scene({0.02});
  c.source.frame = frame_of(cloud, "synthetic_source");
  c.target.frame = frame_of(transformed(*cloud, c.truth), "synthetic_target");
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e9f), hi = -lo;
  for (const auto& p : *cloud) lo = lo.cwiseMin(p.getVector3fMap()), hi = hi.cwiseMax(p.getVector3fMap());
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1), jitter(-noise, noise);
  const size_t stride = cloud->size() / n;
  const size_t n_out = static_cast<size_t>(outliers * static_cast<double>(n) + 0.5);
  std::vector<size_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  c.inlier.assign(n, true);
  for (size_t k = 0; k < n_out; ++k) c.inlier[order[k]] = false;
  const long dim = 16;
  c.source.desc.data.resize(dim, static_cast<long>(n));
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p = (*cloud)[i * stride].getVector3fMap();
    Eigen::Vector3d t;
    if (c.inlier[i]) {
      t = c.truth * p.cast<double>() + Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
    } else {
      const Eigen::Vector3d u(unit(rng), unit(rng), unit(rng));
      t = c.truth * (lo.cast<double>() + u.cwiseProduct((hi - lo).cast<double>()));
    }
    for (auto* side : {&c.source, &c.target}) {
      side->keys.indices.push_back(static_cast<int>(i * stride));
      side->keys.scores.push_back(1);
    }
    c.source.keys.positions.push_back(p);
    c.target.keys.positions.push_back(t.cast<float>());
    for (long d = 0; d < dim; ++d) c.source.desc.data(d, static_cast<long>(i)) = static_cast<float>(unit(rng));
  }
  c.source.desc.valid.assign(n, true);
  c.target.desc = c.source.desc;
  return c;
}

// Uniform 5 cm key points and FPFH at 5res on a preprocessed view (the default
// pipeline's coarse stages).
inline Features fpfh_features(const Frame& frame) {
  const Registry& reg = registry();
  Features f;
  f.frame = frame;
  auto det = reg.create<Detector>("uniform", reg.require(Kind::Detector, "uniform").info->params.with({{"leaf", "5cm"}}));
  auto desc = reg.create<Descriptor>("fpfh", reg.require(Kind::Descriptor, "fpfh").info->params.with({{"radius", "5res"}}));
  f.keys = det->detect(f.frame);
  f.desc = desc->describe(f.frame, f.keys);
  return f;
}

inline std::shared_ptr<Aligner> aligner(const std::string& name, const std::map<std::string, std::string>& values = {}) {
  const auto& info = *registry().require(Kind::Aligner, name).info;
  return registry().create<Aligner>(name, info.params.with(values));
}

}  // namespace reglab::test
