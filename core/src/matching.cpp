#include "reglab/matching.hpp"
#include "reglab/threads.hpp"

#include <algorithm>
#include <atomic>
#include <cstring>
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
  // what an offer must be below to enter a full list (the list is full after its
  // first k offers; before, every offer enters)
  float worst() const { return worst_; }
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

// Exact kNN, the distance matrix never stored: a group of kLanes queries (held
// transposed, dimension by dimension, as two vectors of 8 lanes) meets a tile of
// 1-4 references at a time; their squared distances ((-2 q.r) + |q|^2) + |r|^2
// (the expression of the Eigen products this replaced) are computed in registers,
// and the tile goes to the queries' k-best lists only when one of its distances
// beats a list's worst (rarely, once the lists hold their first k references).
// q.r is a sequential sum over the dimensions, one multiply and one add each (no
// fused multiply-add), so the bits are the same whatever the vector width the
// machine runs it at (the AVX2 copy below, or the baseline: SSE2 on x86-64) and
// whatever the thread count. References are taken kChunk at a time (their
// columns stay in cache while every group of the block passes over them); each
// query still sees them in increasing index, so ties go to the lower index.
constexpr long kLanes = 16;
constexpr long kChunk = 512;
constexpr long kBlock = 256;  // queries per task (kBlock / kLanes groups)
using Lanes = float __attribute__((vector_size(8 * sizeof(float))));  // half a group
using LaneMask = int __attribute__((vector_size(8 * sizeof(int))));
using LaneBits = unsigned long long __attribute__((vector_size(8 * sizeof(int))));

struct Block {
  long start = 0, len = 0;
  std::vector<float> qt;     // group g, dimension d, lane l at (g * dim + d) * kLanes + l (0 beyond len)
  std::vector<float> qnorm;  // group g, lane l at g * kLanes + l
  std::vector<float> worst;  // the same layout: the lists' worst() (-inf beyond len)
  std::vector<KBest> best;
  // With `back` (the mutual check's single pass): per reference, the least
  // (distance, query) this thread has met, a lexicographic minimum, so the
  // threads' minima merge to the same answer in any order.
  std::vector<std::pair<float, int>>* back = nullptr;
};

#if defined(__GNUC__)
#define REGLAB_ALWAYS_INLINE __attribute__((always_inline)) inline
#else
#define REGLAB_ALWAYS_INLINE inline
#endif

// (by reference: a vector of this width passed by value would change the ABI
// with the instruction set)
REGLAB_ALWAYS_INLINE void load(Lanes& v, const float* p) { std::memcpy(&v, p, sizeof v); }

// Offers a tile's distances (t references from j) to the group's lists and
// refreshes their thresholds.
void offer_tile(const float (*tile)[kLanes], long t, long j, Block& b, long g) {
  const long lanes = std::min(kLanes, b.len - g * kLanes);
  for (long r = 0; r < t; ++r)
    for (long l = 0; l < lanes; ++l) {
      KBest& list = b.best[static_cast<size_t>(g * kLanes + l)];
      const float d = tile[r][l];
      if (list.wants(d)) list.offer(d, static_cast<int>(j + r));
    }
  for (long l = 0; l < lanes; ++l)
    b.worst[static_cast<size_t>(g * kLanes + l)] = b.best[static_cast<size_t>(g * kLanes + l)].worst();
}

// lo, hi: one reference's dot products with the group's two halves, made its
// squared distances; `beats` gets the lanes where one is below the list's worst.
REGLAB_ALWAYS_INLINE void finish(Lanes& lo, Lanes& hi, const Lanes& qn_lo, const Lanes& qn_hi, float rn,
                                 const Lanes& w_lo, const Lanes& w_hi, LaneMask& beats) {
  const Lanes zero = {};
  lo = (-2.0f * lo + qn_lo) + rn;
  hi = (-2.0f * hi + qn_hi) + rn;
  lo = lo > zero ? lo : zero;  // std::max(0, d): rounding can make it negative
  hi = hi > zero ? hi : zero;
  beats |= (lo < w_lo) | (hi < w_hi);
}

REGLAB_ALWAYS_INLINE void store(float* to, const Lanes& lo, const Lanes& hi) {
  std::memcpy(to, &lo, sizeof lo);
  std::memcpy(to + 8, &hi, sizeof hi);
}

// The tile's distances of one reference (lo, hi) against its least (distance,
// query) so far; the lanes beyond the block's queries do not take part.
REGLAB_ALWAYS_INLINE void backward_step(const Lanes& lo, const Lanes& hi, long j, Block& b, long g) {
  std::pair<float, int>& least = (*b.back)[static_cast<size_t>(j)];
  const long lanes = std::min(kLanes, b.len - g * kLanes);
  const int n = static_cast<int>(lanes);
  const LaneMask lane = {0, 1, 2, 3, 4, 5, 6, 7};
  const LaneMask hit = ((lo <= least.first) & (lane < n)) | ((hi <= least.first) & (lane + 8 < n));
  const LaneBits bits = reinterpret_cast<LaneBits>(hit);
  if ((bits[0] | bits[1] | bits[2] | bits[3]) == 0) return;
  for (long l = 0; l < lanes; ++l) {
    const float d = l < 8 ? lo[l] : hi[l - 8];
    const int i = static_cast<int>(b.start + g * kLanes + l);
    if (least.second < 0 || d < least.first || (d == least.first && i < least.second)) least = {d, i};
  }
}

// T (1, 2 or 4) references from column j of `ref` (dim x nr, column-major)
// against group g, the accumulators named (held in registers).
// With Backward, each reference's least (distance, query) too (backward_step).
template <long T, bool Backward>
REGLAB_ALWAYS_INLINE void tile_step(const float* ref, const float* rnorm, long dim, long j, long open_until, Block& b,
                                    long g) {
  static_assert(T == 1 || T == 2 || T == 4, "tile width");
  const float* qt = b.qt.data() + g * dim * kLanes;
  const float* r0 = ref + j * dim;
  const float* r1 = r0 + (T > 1 ? dim : 0);
  const float* r2 = r0 + (T > 2 ? 2 * dim : 0);
  const float* r3 = r0 + (T > 2 ? 3 * dim : 0);
  Lanes a0 = {}, b0 = {}, a1 = {}, b1 = {}, a2 = {}, b2 = {}, a3 = {}, b3 = {};
  for (long d = 0; d < dim; ++d) {
    Lanes lo, hi;
    load(lo, qt + d * kLanes);
    load(hi, qt + d * kLanes + 8);
    a0 += lo * r0[d];
    b0 += hi * r0[d];
    if constexpr (T > 1) {
      a1 += lo * r1[d];
      b1 += hi * r1[d];
    }
    if constexpr (T > 2) {
      a2 += lo * r2[d];
      b2 += hi * r2[d];
      a3 += lo * r3[d];
      b3 += hi * r3[d];
    }
  }
  Lanes qn_lo, qn_hi, w_lo, w_hi;
  load(qn_lo, b.qnorm.data() + g * kLanes);
  load(qn_hi, b.qnorm.data() + g * kLanes + 8);
  load(w_lo, b.worst.data() + g * kLanes);
  load(w_hi, b.worst.data() + g * kLanes + 8);
  LaneMask beats = {};
  finish(a0, b0, qn_lo, qn_hi, rnorm[j], w_lo, w_hi, beats);
  if constexpr (T > 1) finish(a1, b1, qn_lo, qn_hi, rnorm[j + 1], w_lo, w_hi, beats);
  if constexpr (T > 2) {
    finish(a2, b2, qn_lo, qn_hi, rnorm[j + 2], w_lo, w_hi, beats);
    finish(a3, b3, qn_lo, qn_hi, rnorm[j + 3], w_lo, w_hi, beats);
  }
  if constexpr (Backward) {
    backward_step(a0, b0, j, b, g);
    if constexpr (T > 1) backward_step(a1, b1, j + 1, b, g);
    if constexpr (T > 2) {
      backward_step(a2, b2, j + 2, b, g);
      backward_step(a3, b3, j + 3, b, g);
    }
  }
  const LaneBits bits = reinterpret_cast<LaneBits>(beats);
  if (j >= open_until && (bits[0] | bits[1] | bits[2] | bits[3]) == 0) return;
  float tile[T][kLanes];
  store(tile[0], a0, b0);
  if constexpr (T > 1) store(tile[1], a1, b1);
  if constexpr (T > 2) {
    store(tile[2], a2, b2);
    store(tile[3], a3, b3);
  }
  offer_tile(tile, T, j, b, g);
}

// Tile: references per step (4 where 16 vector registers of 8 floats hold the
// accumulators, 2 at the baseline's 4 floats); the bits do not depend on it.
template <long Tile, bool Backward>
REGLAB_ALWAYS_INLINE void scan_block_as(const float* ref, const float* rnorm, long dim, long nr, long open_until,
                                        Block& b) {
  const long groups = (b.len + kLanes - 1) / kLanes;
  for (long c0 = 0; c0 < nr; c0 += kChunk) {
    const long c1 = std::min(nr, c0 + kChunk);
    for (long g = 0; g < groups; ++g) {
      long j = c0;
      for (; j + Tile <= c1; j += Tile) tile_step<Tile, Backward>(ref, rnorm, dim, j, open_until, b, g);
      for (; j < c1; ++j) tile_step<1, Backward>(ref, rnorm, dim, j, open_until, b, g);
    }
  }
}

template <long Tile>
REGLAB_ALWAYS_INLINE void scan_block(const float* ref, const float* rnorm, long dim, long nr, long open_until,
                                     Block& b) {
  if (b.back)
    scan_block_as<Tile, true>(ref, rnorm, dim, nr, open_until, b);
  else
    scan_block_as<Tile, false>(ref, rnorm, dim, nr, open_until, b);
}

void scan_block_baseline(const float* ref, const float* rnorm, long dim, long nr, long open_until, Block& b) {
  scan_block<2>(ref, rnorm, dim, nr, open_until, b);
}

#if defined(__GNUC__) && defined(__x86_64__)
__attribute__((target("avx2"))) void scan_block_avx2(const float* ref, const float* rnorm, long dim, long nr,
                                                    long open_until, Block& b) {
  scan_block<4>(ref, rnorm, dim, nr, open_until, b);
}
#endif

std::atomic<bool> wide_allowed{true};

using Scan = void (*)(const float*, const float*, long, long, long, Block&);

// The AVX2 copy where the CPU has it (and the test hook allows it), else the baseline.
Scan scan_kernel() {
#if defined(__GNUC__) && defined(__x86_64__)
  if (wide_allowed.load() && __builtin_cpu_supports("avx2")) return scan_block_avx2;
#endif
  return scan_block_baseline;
}

// The k nearest references of every query; with `backward`, also every
// reference's nearest query (packed index, -1 for none) from the same distances,
// in the same pass: the least (distance, query index), so ties go to the lower
// index whatever the thread count.
std::vector<std::vector<Correspondence>> knn(const Packed& q, const Packed& r, int k, int threads,
                                             std::vector<int>* backward = nullptr) {
  const long nq = q.data.cols(), nr = r.data.cols(), dim = q.data.rows();
  std::vector<std::vector<Correspondence>> out(static_cast<size_t>(nq));
  if (backward) backward->assign(static_cast<size_t>(nr), -1);
  if (nq == 0 || nr == 0 || k <= 0) return out;
  const std::pair<float, int> none{std::numeric_limits<float>::infinity(), -1};
  std::vector<std::vector<std::pair<float, int>>> least;  // per thread, per reference
  const int nthreads = thread_count(threads);
  if (backward)
    least.assign(static_cast<size_t>(nthreads), std::vector<std::pair<float, int>>(static_cast<size_t>(nr), none));
  const long nblocks = (nq + kBlock - 1) / kBlock;
  const int kk = static_cast<int>(std::min<long>(k, nr));
  const Scan scan = scan_kernel();
#pragma omp parallel num_threads(nthreads)
  {
    Block b;
#ifdef _OPENMP
    if (backward) b.back = &least[static_cast<size_t>(omp_get_thread_num())];
#else
    if (backward) b.back = &least[0];
#endif
    b.qt.resize(static_cast<size_t>(kBlock * dim));
    b.qnorm.resize(static_cast<size_t>(kBlock));
    b.worst.resize(static_cast<size_t>(kBlock));
    b.best.assign(static_cast<size_t>(kBlock), KBest(kk));
#pragma omp for schedule(dynamic)
    for (long blk = 0; blk < nblocks; ++blk) {
      b.start = blk * kBlock;
      b.len = std::min(kBlock, nq - b.start);
      for (long i = 0; i < kBlock; ++i) {
        const long g = i / kLanes, l = i % kLanes;
        const bool in = i < b.len;
        for (long d = 0; d < dim; ++d)
          b.qt[static_cast<size_t>((g * dim + d) * kLanes + l)] = in ? q.data(d, b.start + i) : 0.0f;
        b.qnorm[static_cast<size_t>(i)] = in ? q.sq_norm[b.start + i] : 0.0f;
        b.worst[static_cast<size_t>(i)] = in ? std::numeric_limits<float>::infinity()
                                             : -std::numeric_limits<float>::infinity();
        b.best[static_cast<size_t>(i)].clear();
      }
      scan(r.data.data(), r.sq_norm.data(), dim, nr, kk, b);
      for (long i = 0; i < b.len; ++i) {
        auto& list = out[static_cast<size_t>(b.start + i)];
        for (const auto& [d, j] : b.best[static_cast<size_t>(i)].best()) list.push_back({-1, j, std::sqrt(d)});
      }
    }
  }
  if (backward)
    for (long j = 0; j < nr; ++j) {
      std::pair<float, int> m = none;
      for (const auto& mine : least) {
        const auto& c = mine[static_cast<size_t>(j)];
        if (c.second >= 0 && (m.second < 0 || c.first < m.first || (c.first == m.first && c.second < m.second))) m = c;
      }
      (*backward)[static_cast<size_t>(j)] = m.second;
    }
  return out;
}

}  // namespace

namespace detail {
void allow_wide_matching_kernel(bool allowed) { wide_allowed.store(allowed); }
}  // namespace detail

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
  // the mutual check's nearest sources come from the same pass and distances
  std::vector<int> backward;
  auto forward = knn(s, t, k, o.threads, o.mutual ? &backward : nullptr);
  for (size_t i = 0; i < forward.size(); ++i) {
    const auto& list = forward[i];
    if (list.empty()) continue;
    if (ratio && list.size() >= 2 && !(list[0].distance < o.ratio * list[1].distance)) continue;
    const int keep = (o.mutual || ratio) ? 1 : std::min<int>(o.k, static_cast<int>(list.size()));
    for (int m = 0; m < keep; ++m) {
      const auto& c = list[static_cast<size_t>(m)];
      if (o.mutual) {
        if (backward[static_cast<size_t>(c.target)] != static_cast<int>(i)) continue;
      }
      result.push_back({s.original[i], t.original[static_cast<size_t>(c.target)], c.distance});
    }
  }
  return result;
}

}  // namespace reglab
