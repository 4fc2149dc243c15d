#pragma once
// Correspondences from descriptors for the correspondence-based aligners (fgr,
// gnc_tls): nearest neighbours in feature space, exact (core matching's distance
// kernel, reglab/matching.hpp, or a FLANN k-d tree as Open3D's KDTreeFlann on its
// Feature), the reciprocity test and the tuple test of
// Zhou, Park, Koltun, "Fast Global Registration", ECCV 2016. Header only: the
// plugin kit's library keeps its source list.
#include <flann/flann.hpp>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "reglab/matching.hpp"
#include "reglab/types.hpp"

namespace reglab::support {

namespace feature_pairs_detail {

// The valid, finite columns of a descriptor matrix, packed row-major for FLANN
// (an Eigen column of `dim` floats is a FLANN row).
struct PackedFeatures {
  std::vector<float> data;
  std::vector<int> original;  // packed row -> descriptor column
  size_t dim = 0;
};

inline PackedFeatures pack(const Descriptors& d) {
  PackedFeatures p;
  p.dim = static_cast<size_t>(d.dim());
  for (long i = 0; i < d.size(); ++i) {
    const bool valid = (i < static_cast<long>(d.valid.size()) ? d.valid[static_cast<size_t>(i)] : true) &&
                       d.data.col(i).allFinite();
    if (!valid) continue;
    p.original.push_back(static_cast<int>(i));
    p.data.insert(p.data.end(), d.data.col(i).data(), d.data.col(i).data() + d.dim());
  }
  return p;
}

// For each row of `query`, the packed index of its nearest row of `data` (exact).
inline std::vector<int> nearest_rows(PackedFeatures& data, PackedFeatures& query, int threads) {
  std::vector<int> out(query.original.size(), -1);
  if (data.original.empty() || query.original.empty() || data.dim == 0) return out;
  flann::Matrix<float> dm(data.data.data(), data.original.size(), data.dim);
  flann::Index<flann::L2<float>> index(dm, flann::KDTreeSingleIndexParams(15));
  index.buildIndex();
  flann::Matrix<float> qm(query.data.data(), query.original.size(), query.dim);
  std::vector<float> d2(out.size());
  flann::Matrix<int> im(out.data(), out.size(), 1);
  flann::Matrix<float> dd(d2.data(), d2.size(), 1);
  flann::SearchParams params(-1, 0.0f, true);  // exact
  params.cores = std::max(1, threads);
  index.knnSearch(qm, im, dd, 1, params);
  return out;
}

}  // namespace feature_pairs_detail

enum class FeatureSearch { KdTree, BruteForce };

// The nearest target descriptor of every valid source descriptor; with
// `reciprocity`, only the pairs that are also each other's nearest source
// (mutual nearest neighbours, FGR's reciprocity test). In source order; the
// distance field is the descriptor distance. Exact either way (a FLANN k-d tree,
// as Open3D's KDTreeFlann on its Feature, or reglab::match with its mutual
// check), so the result does not depend on the thread count; the two searches
// may differ only on exact ties.
inline std::vector<Correspondence> nearest_feature_pairs(const Descriptors& source, const Descriptors& target,
                                                         bool reciprocity, int threads,
                                                         FeatureSearch search = FeatureSearch::KdTree) {
  using namespace feature_pairs_detail;
  std::vector<Correspondence> out;
  if (source.dim() != target.dim() || source.dim() == 0) return out;
  if (search == FeatureSearch::BruteForce) {
    MatchOptions o;
    o.mutual = reciprocity;
    o.threads = std::max(1, threads);
    for (Correspondence c : match(source, target, o)) {
      c.distance = (source.data.col(c.source) - target.data.col(c.target)).norm();
      out.push_back(c);
    }
    return out;
  }
  PackedFeatures s = pack(source), t = pack(target);
  std::vector<int> forward = nearest_rows(t, s, threads), backward;
  if (reciprocity) backward = nearest_rows(s, t, threads);
  for (size_t i = 0; i < forward.size(); ++i) {
    const int j = forward[i];
    if (j < 0 || j >= static_cast<int>(t.original.size())) continue;
    if (reciprocity && backward[static_cast<size_t>(j)] != static_cast<int>(i)) continue;
    const auto a = source.data.col(s.original[i]), b = target.data.col(t.original[static_cast<size_t>(j)]);
    out.push_back({s.original[i], t.original[static_cast<size_t>(j)], (a - b).norm()});
  }
  return out;
}

// FGR's tuple test: draws three correspondences at a time (seeded generator,
// 100 x the correspondence count draws at most, as Open3D) and keeps all three
// when the three edge lengths they span agree between source and target within
// the ratio `scale` (both ways); stops after `max_tuples` accepted tuples. The
// result may repeat a correspondence (it then weighs more, as in Open3D).
inline std::vector<Correspondence> tuple_test(const std::vector<Correspondence>& pairs,
                                              const std::vector<Eigen::Vector3f>& source,
                                              const std::vector<Eigen::Vector3f>& target, double scale,
                                              long max_tuples, uint64_t seed) {
  std::vector<Correspondence> out;
  const size_t n = pairs.size();
  if (n < 3) return out;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  const long trials = static_cast<long>(n) * 100;
  long accepted = 0;
  auto agrees = [scale](double ls, double lt) { return ls * scale < lt && lt < ls / scale; };
  for (long trial = 0; trial < trials && accepted < max_tuples; ++trial) {
    const Correspondence* c[3] = {&pairs[pick(rng)], &pairs[pick(rng)], &pairs[pick(rng)]};
    bool ok = true;
    for (int e = 0; e < 3 && ok; ++e) {
      const Correspondence& a = *c[e];
      const Correspondence& b = *c[(e + 1) % 3];
      const double ls = (source[static_cast<size_t>(a.source)] - source[static_cast<size_t>(b.source)]).norm();
      const double lt = (target[static_cast<size_t>(a.target)] - target[static_cast<size_t>(b.target)]).norm();
      ok = agrees(ls, lt);
    }
    if (!ok) continue;
    for (const auto* p : c) out.push_back(*p);
    ++accepted;
  }
  return out;
}

}  // namespace reglab::support
