#include "reglab/matching.hpp"
#include "reglab/threads.hpp"

#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace reglab {

namespace {

// Valid columns of a descriptor matrix, packed.
struct Packed {
  Eigen::MatrixXf data;       // dim x m
  std::vector<int> original;  // packed column -> original index
  Eigen::VectorXf sq_norm;
};

Packed pack(const Descriptors& d) {
  Packed p;
  for (long i = 0; i < d.size(); ++i) {
    const bool valid = (i < static_cast<long>(d.valid.size()) ? d.valid[i] : true) && d.data.col(i).allFinite();
    if (valid) p.original.push_back(static_cast<int>(i));
  }
  p.data.resize(d.dim(), static_cast<long>(p.original.size()));
  for (size_t j = 0; j < p.original.size(); ++j) p.data.col(static_cast<long>(j)) = d.data.col(p.original[j]);
  p.sq_norm = p.data.colwise().squaredNorm().transpose();
  return p;
}

int thread_count(int threads) {
#ifdef _OPENMP
  return threads > 0 ? threads : thread_budget();
#else
  (void)threads;
  return 1;
#endif
}

// The k smallest (distance, index) pairs of one query, in order, offered in
// increasing index: an insertion into a short sorted list (k is small: 1-10),
// with the k-th distance kept apart for the quick rejection of most offers. Ties
// go to the lower index, as std::partial_sort over (distance, index) pairs orders them.
class KBest {
 public:
  explicit KBest(int k) : k_(k) { best_.reserve(static_cast<size_t>(k) + 1); }
  void clear() { best_.clear(), worst_ = std::numeric_limits<float>::infinity(); }
  bool wants(float d) const { return d < worst_ || static_cast<int>(best_.size()) < k_; }
  void offer(float d, int j) {
    auto at = best_.end();
    while (at != best_.begin() && d < (at - 1)->first) --at;
    best_.insert(at, {d, j});
    if (static_cast<int>(best_.size()) > k_) best_.pop_back();
    if (static_cast<int>(best_.size()) == k_) worst_ = best_.back().first;
  }
  const std::vector<std::pair<float, int>>& best() const { return best_; }

 private:
  int k_;
  float worst_ = std::numeric_limits<float>::infinity();
  std::vector<std::pair<float, int>> best_;
};

// Exact kNN by blocked distance matrices (GEMM); k smallest per query column.
// The block's matrix is read column by column (contiguous), each of its rows
// feeding that query's k-best list, rather than row by row across the whole matrix.
std::vector<std::vector<Correspondence>> knn(const Packed& q, const Packed& r, int k, int threads) {
  const long nq = q.data.cols(), nr = r.data.cols();
  std::vector<std::vector<Correspondence>> out(static_cast<size_t>(nq));
  if (nq == 0 || nr == 0 || k <= 0) return out;
  const long block = 256;
  const long nblocks = (nq + block - 1) / block;
  const int kk = static_cast<int>(std::min<long>(k, nr));
#pragma omp parallel num_threads(thread_count(threads))
  {
    Eigen::MatrixXf d2;
    std::vector<KBest> best(static_cast<size_t>(block), KBest(kk));
#pragma omp for schedule(dynamic)
    for (long b = 0; b < nblocks; ++b) {
      const long start = b * block, len = std::min(block, nq - start);
      // squared distances: |q|^2 + |r|^2 - 2 q.r  (len x nr)
      d2 = -2.0f * (q.data.middleCols(start, len).transpose() * r.data);
      d2.colwise() += q.sq_norm.segment(start, len);
      d2.rowwise() += r.sq_norm.transpose();
      for (long i = 0; i < len; ++i) best[static_cast<size_t>(i)].clear();
      for (long j = 0; j < nr; ++j) {
        const float* col = d2.col(j).data();
        for (long i = 0; i < len; ++i) {
          const float d = std::max(0.0f, col[i]);
          KBest& list = best[static_cast<size_t>(i)];
          if (list.wants(d)) list.offer(d, static_cast<int>(j));
        }
      }
      for (long i = 0; i < len; ++i) {
        auto& list = out[static_cast<size_t>(start + i)];
        for (const auto& [d, j] : best[static_cast<size_t>(i)].best()) list.push_back({-1, j, std::sqrt(d)});
      }
    }
  }
  return out;
}

}  // namespace

std::vector<std::vector<Correspondence>> knn_match(const Descriptors& source, const Descriptors& target, int k,
                                                   int threads) {
  std::vector<std::vector<Correspondence>> out(static_cast<size_t>(source.size()));
  if (source.dim() != target.dim()) return out;
  const Packed s = pack(source), t = pack(target);
  auto packed = knn(s, t, k, threads);
  for (size_t i = 0; i < packed.size(); ++i) {
    auto& list = out[static_cast<size_t>(s.original[i])];
    for (auto c : packed[i]) list.push_back({s.original[i], t.original[static_cast<size_t>(c.target)], c.distance});
  }
  return out;
}

std::vector<Correspondence> match(const Descriptors& source, const Descriptors& target, const MatchOptions& o) {
  std::vector<Correspondence> result;
  if (source.dim() != target.dim()) return result;
  const Packed s = pack(source), t = pack(target);
  const bool ratio = o.ratio < 1.0f;
  const int k = std::max(o.k, ratio ? 2 : 1);
  auto forward = knn(s, t, k, o.threads);
  std::vector<std::vector<Correspondence>> backward;
  if (o.mutual) backward = knn(t, s, 1, o.threads);
  for (size_t i = 0; i < forward.size(); ++i) {
    const auto& list = forward[i];
    if (list.empty()) continue;
    if (ratio && list.size() >= 2 && !(list[0].distance < o.ratio * list[1].distance)) continue;
    const int keep = (o.mutual || ratio) ? 1 : std::min<int>(o.k, static_cast<int>(list.size()));
    for (int m = 0; m < keep; ++m) {
      const auto& c = list[static_cast<size_t>(m)];
      if (o.mutual) {
        const auto& back = backward[static_cast<size_t>(c.target)];
        if (back.empty() || back[0].target != static_cast<int>(i)) continue;
      }
      result.push_back({s.original[i], t.original[static_cast<size_t>(c.target)], c.distance});
    }
  }
  return result;
}

}  // namespace reglab
