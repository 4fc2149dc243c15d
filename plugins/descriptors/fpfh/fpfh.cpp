// Fast Point Feature Histograms (Rusu, Blodow, Beetz, ICRA 2009): 33-bin
// histograms of the angles between normals around each key point, computed over
// the whole frame as search surface. The values of PCL's FPFHEstimation(OMP)
// (the same neighbourhoods, pcl::computePairFeatures, binning and weighting, in
// the same arithmetic and order), computed faster:
//  - the neighbour searches are batched (reglab::NearestNeighbours, one parallel
//    FLANN batch; PCL's per-point pcl::search::KdTree queries inside an OpenMP
//    loop open a FLANN parallel region per query);
//  - each surface point's SPFH is computed once, only for the points within
//    `radius` of a key point (as PCL's estimator does), and each key point's
//    neighbourhood is searched once (PCL searches it twice: once to find the
//    points needing an SPFH, once to weight them);
//  - a pair of two such points is computed once for both of their SPFHs, which
//    are counted in integers and summed as PCL sums them (spfh_table);
//  - the pair features of one point are computed eight partners at a time in
//    vector lanes (pair_features.hpp: the same bits; on a room view at 1 thread
//    the describe stage went from 0.328 to 0.188 s).
// Equal to PCL's FPFHEstimation bit for bit on a real capture
// (tests/descriptors). Every key point's histogram depends on its own
// neighbourhood only, so the thread count does not change it.
#include <Eigen/Core>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "reglab/nearest.hpp"
#include "reglab/plugin.hpp"
#include "reglab/support/support.hpp"

#include "pair_features.hpp"

namespace {

using reglab::fpfh::kBins;
using reglab::fpfh::PairBatch;
using reglab::fpfh::PairBins;
using reglab::fpfh::pair_bins;
constexpr int kDim = 3 * kBins;    // 33
using Histogram = std::array<float, kDim>;

// What the plugin reads from its parameters, once.
struct Settings {
  reglab::Length radius;
  long long threads = 0;
  explicit Settings(const reglab::Params& p) : radius(p.length("radius")), threads(p.integer("threads")) {}
};

// A point's SPFH from its bin counts: PCL adds 100 / (neighbours - 1) to a bin
// per pair, in the neighbours' order; every addend of a bin is that same value,
// so the sum is the same in any order, and counting first gives PCL's bits.
using Counts = std::array<int, kDim>;

Histogram spfh_of(const Counts& count, size_t n_neighbours) {
  Histogram h{};
  const float hist_incr = 100.0f / static_cast<float>(n_neighbours - 1);
  for (int b = 0; b < kDim; ++b)
    for (int c = 0; c < count[static_cast<size_t>(b)]; ++c) h[static_cast<size_t>(b)] += hist_incr;
  return h;
}

inline void count_bins(const PairBins& b, int* count) {
  if (b.f1 == PairBins::kNone) return;
  ++count[b.f1], ++count[kBins + b.f2], ++count[2 * kBins + b.f3];
}

// The same, into counts other threads add to as well (integers: the order of
// the additions does not matter).
inline void count_bins_shared(const PairBins& b, int* count) {
  if (b.f1 == PairBins::kNone) return;
  __atomic_fetch_add(&count[b.f1], 1, __ATOMIC_RELAXED);
  __atomic_fetch_add(&count[kBins + b.f2], 1, __ATOMIC_RELAXED);
  __atomic_fetch_add(&count[2 * kBins + b.f3], 1, __ATOMIC_RELAXED);
}

// The SPFH of every needed point (`needed`: surface indices, ascending; `row_of`:
// surface index -> row in `table`). A pair of two needed points within the radius
// of each other (the radius test is symmetric: FLANN's squared distance is the
// same both ways) is computed once, by the lower index, which counts its bins for
// both: half the arccosines and arctangents. Each needed point's pairs are
// computed as the search finds its neighbourhood (visit_neighbours, in the
// search's own order: the counts are integers, the order does not matter), so no
// list is stored.
void spfh_table(const reglab::Cloud& surface, const reglab::NearestNeighbours& index, double radius, int threads,
                const std::vector<int>& needed, const std::vector<int>& row_of, std::vector<Histogram>& table) {
  table.assign(needed.size(), Histogram{});
  std::vector<Eigen::Vector3f> queries(needed.size());
  for (size_t r = 0; r < needed.size(); ++r) queries[r] = surface[static_cast<size_t>(needed[r])].getVector3fMap();
  // per row: its neighbour count, what its own pairs count (its visit only) and
  // what lower rows count for it (from any thread)
  std::vector<size_t> neighbours(needed.size(), 0);
  std::vector<Counts> own(needed.size(), Counts{}), given(needed.size(), Counts{});
  index.visit_neighbours(queries, radius, threads, false, [&](size_t r, const reglab::Neighbourhood& nn) {
    const int p = needed[r];
    const reglab::Point& a = surface[static_cast<size_t>(p)];
    int* mine = own[r].data();
    neighbours[r] = nn.size();
    // the pairs this row computes, PairBatch::kLanes at a time: the partner, and
    // its row when it is a needed point (else -1: it needs no SPFH)
    const reglab::Point* partner[PairBatch::kLanes];
    long partner_row[PairBatch::kLanes];
    PairBatch::Result batch;
    const PairBins* bins = batch.bins;
    int n = 0;
    const auto flush = [&] {
      PairBatch::pairs(a, partner, n, batch);
      for (int l = 0; l < n; ++l) {
        count_bins(bins[l], mine);
        if (partner_row[l] < 0) continue;
        int* theirs = given[static_cast<size_t>(partner_row[l])].data();
        count_bins_shared(bins[l].symmetric ? bins[l] : pair_bins(*partner[l], a), theirs);
      }
      n = 0;
    };
    for (const int q : nn) {
      if (q == p) continue;
      const int rq = row_of[static_cast<size_t>(q)];
      if (rq >= 0 && q < p) continue;  // q's pair: counted by q
      partner[n] = &surface[static_cast<size_t>(q)];
      partner_row[n] = rq;
      if (++n == PairBatch::kLanes) flush();
    }
    if (n > 0) flush();
  });
#pragma omp parallel for num_threads(threads) schedule(static)
  for (long r = 0; r < static_cast<long>(needed.size()); ++r) {
    const auto k = static_cast<size_t>(r);
    if (neighbours[k] == 0) continue;
    Counts c = own[k];
    for (int b = 0; b < kDim; ++b) c[static_cast<size_t>(b)] += given[k][static_cast<size_t>(b)];
    table[k] = spfh_of(c, neighbours[k]);
  }
}

// PCL FPFHEstimation::weightPointSPFHSignature: the SPFHs of the neighbours
// (not the point itself: squared distance 0), weighted by 1 / squared distance,
// each third normalised to sum to 100. Each third's sum is added in PCL's order
// (neighbours, then bins) in a register of its own, the three side by side: one
// sum kept in memory and reloaded bin after bin was a chain of store-to-load
// latencies, 60 % of this loop's samples on a room view. The same additions in
// the same order: the same bits.
void weighted(const std::vector<Histogram>& table, const std::vector<int>& row_of, const reglab::Neighbourhood& nn,
              Histogram& out) {
  constexpr size_t dim = kDim, bins = kBins;
  out.fill(0.0f);
  double s0 = 0, s1 = 0, s2 = 0;
  for (size_t n = 0; n < nn.size(); ++n) {
    const float d2 = nn.sq_distance[n];
    if (d2 == 0) continue;
    const float weight = 1.0f / d2;
    const Histogram& h = table[static_cast<size_t>(row_of[static_cast<size_t>(nn[n])])];
    Histogram v;
    for (size_t b = 0; b < dim; ++b) v[b] = h[b] * weight, out[b] += v[b];
    for (size_t b = 0; b < bins; ++b) s0 += v[b], s1 += v[bins + b], s2 += v[2 * bins + b];
  }
  const double sum[3] = {s0, s1, s2};
  for (size_t b = 0; b < dim; ++b) {
    const double s = sum[b / bins];
    out[b] = static_cast<float>(out[b] * (s != 0 ? 100.0 / s : 0.0));
  }
}

class Fpfh : public reglab::Descriptor {
 public:
  explicit Fpfh(const reglab::Params& p) : s_(p) {}

  reglab::Descriptors describe(const reglab::Frame& frame, const reglab::Keypoints& kp) const override {
    reglab::Descriptors d;
    d.data = Eigen::MatrixXf::Zero(kDim, static_cast<long>(kp.size()));
    d.valid.assign(kp.size(), false);
    if (kp.size() == 0) return d;
    reglab::support::require_points(frame, 1, "fpfh");
    const double radius = reglab::support::length_m(s_.radius, "radius", frame, "fpfh");
    const int threads = reglab::support::threads(s_.threads);
    const auto surface = reglab::support::surface_with_normals(frame, "fpfh");
    if (surface->empty()) return d;
    const reglab::NearestNeighbours index(*surface);  // surface is dense: its indices are the tree's

    // The surface points within the radius of a key point need an SPFH: found
    // by a first search of the key points' neighbourhoods, unsorted; a second,
    // sorted, weights them (PCL weights in the search's order). Searching twice
    // costs less than keeping the lists.
    std::vector<char> near_key(surface->size(), 0);
    index.visit_neighbours(kp.positions, radius, threads, false, [&](size_t, const reglab::Neighbourhood& nn) {
      for (const int q : nn) __atomic_store_n(&near_key[static_cast<size_t>(q)], char{1}, __ATOMIC_RELAXED);
    });
    std::vector<int> row_of(surface->size(), -1);
    std::vector<int> needed;
    for (size_t q = 0; q < surface->size(); ++q)
      if (near_key[q]) row_of[q] = static_cast<int>(needed.size()), needed.push_back(static_cast<int>(q));

    // The SPFH of every needed point.
    std::vector<Histogram> table;
    spfh_table(*surface, index, radius, threads, needed, row_of, table);

    std::vector<char> ok(kp.size(), 0);  // not std::vector<bool>: threads write neighbouring entries
    index.visit_neighbours(kp.positions, radius, threads, true, [&](size_t k, const reglab::Neighbourhood& nn) {
      Histogram out;
      weighted(table, row_of, nn, out);
      const Eigen::Map<const Eigen::VectorXf> h(out.data(), kDim);
      if (!h.allFinite() || !(h.squaredNorm() > 0)) return;
      d.data.col(static_cast<long>(k)) = h;
      ok[k] = 1;
    });
    size_t invalid = 0;
    for (size_t k = 0; k < kp.size(); ++k) d.valid[k] = ok[k] != 0, invalid += ok[k] == 0;
    if (invalid)
      spdlog::info("fpfh: {} of {} key points have too few neighbours within {:.4f} m and are marked invalid", invalid,
                   kp.size(), radius);
    return d;
  }

 private:
  Settings s_;
};

}  // namespace

REGLAB_PLUGIN(Fpfh, "fpfh", "1.0.0", "Fast Point Feature Histograms, 33 bins (Rusu 2009, PCL FPFHEstimation's values)",
              {reglab::p_length("radius", "5res", 1e-4, 10.0, "feature radius (must exceed the normals radius)"),
               reglab::p_int("threads", 0, 0, 1024, "OpenMP threads (0 = this run's share of the thread budget)")})
