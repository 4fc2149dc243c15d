#include "reglab/cpu.hpp"
#include "reglab/matching.hpp"
#include "test_support.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>

using namespace reglab;

static Descriptors make(std::initializer_list<std::vector<float>> cols) {
  Descriptors d;
  const long dim = static_cast<long>(cols.begin()->size());
  d.data.resize(dim, static_cast<long>(cols.size()));
  long j = 0;
  for (const auto& c : cols) {
    for (long i = 0; i < dim; ++i) d.data(i, j) = c[static_cast<size_t>(i)];
    ++j;
  }
  d.valid.assign(cols.size(), true);
  return d;
}

TEST_CASE("knn_match finds exact nearest neighbours in order") {
  const Descriptors s = make({{0, 0}, {10, 10}});
  const Descriptors t = make({{9, 9}, {1, 0}, {0, 3}});
  const auto knn = knn_match(s, t, 2);
  REQUIRE(knn.size() == 2);
  REQUIRE(knn[0].size() == 2);
  CHECK(knn[0][0].target == 1);
  CHECK(knn[0][0].distance == Approx(1.0f));
  CHECK(knn[0][1].target == 2);
  CHECK(knn[0][1].distance == Approx(3.0f));
  CHECK(knn[1][0].target == 0);
  CHECK(knn[1][0].distance == Approx(std::sqrt(2.0f)));
  CHECK(knn[1][0].source == 1);
}

TEST_CASE("invalid descriptors never match") {
  Descriptors s = make({{0, 0}, {5, 5}});
  Descriptors t = make({{0, 0}, {5, 5}});
  s.valid[1] = false;
  t.valid[0] = false;
  const auto knn = knn_match(s, t, 1);
  CHECK(knn[1].empty());
  REQUIRE(knn[0].size() == 1);
  CHECK(knn[0][0].target == 1);  // the only valid target
  t.data(0, 1) = std::numeric_limits<float>::quiet_NaN();
  const auto none = match(s, t, {});
  CHECK(none.empty());  // a NaN column is treated as invalid
}

TEST_CASE("mutual check keeps only reciprocal pairs") {
  // s0 and s1 both nearest to t0; t0's nearest is s1
  const Descriptors s = make({{0, 0}, {1, 0}});
  const Descriptors t = make({{1.2f, 0}, {10, 10}});
  MatchOptions o;
  o.mutual = true;
  const auto m = match(s, t, o);
  REQUIRE(m.size() == 1);
  CHECK(m[0].source == 1);
  CHECK(m[0].target == 0);
  o.mutual = false;
  CHECK(match(s, t, o).size() == 2);
}

TEST_CASE("ratio test drops ambiguous matches") {
  const Descriptors s = make({{0, 0}, {5, 0}});
  const Descriptors t = make({{1, 0}, {-1.05f, 0}, {5, 0.1f}, {100, 0}});
  MatchOptions o;
  o.ratio = 0.8f;
  const auto m = match(s, t, o);
  REQUIRE(m.size() == 1);  // s0 is ambiguous (1 vs 1.05), s1 is clear
  CHECK(m[0].source == 1);
  CHECK(m[0].target == 2);
}

TEST_CASE("matching agrees with brute force on random descriptors, whatever the thread count") {
  std::srand(3);
  Descriptors s, t;
  s.data = Eigen::MatrixXf::Random(33, 700);
  t.data = Eigen::MatrixXf::Random(33, 650);
  s.valid.assign(700, true);
  t.valid.assign(650, true);
  const auto a = knn_match(s, t, 3, 1), b = knn_match(s, t, 3, 2);
  for (long i = 0; i < 700; i += 37) {
    Eigen::Index best;
    const float d = (t.data.colwise() - s.data.col(i)).colwise().norm().minCoeff(&best);
    CHECK(a[static_cast<size_t>(i)][0].target == best);
    CHECK(a[static_cast<size_t>(i)][0].distance == Approx(d).epsilon(1e-4));
  }
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t k = 0; k < 3; ++k) CHECK(a[i][k].target == b[i][k].target);
}

// Eigen's own threads (its OpenMP GEMM) once ran inside knn_match's one-thread
// region: the distances then differed in their last bits from the same blocks
// computed with two threads (on descriptors with ties, the chosen neighbours too),
// and took 8x the time. reglab_core builds with EIGEN_DONT_PARALLELIZE (PUBLIC);
// knn_match has its own kernel since, and the test holds it to the same rule.
TEST_CASE("knn_match: the same neighbours and the same distance bits with 1, 2 and 3 threads") {
  std::mt19937 g(5);
  std::uniform_int_distribution<int> level(0, 20);  // quantised values: many equal distances
  for (const int dim : {33, 352}) {
    Descriptors s, t;
    s.data.resize(dim, 900);
    t.data.resize(dim, 1100);
    for (long i = 0; i < s.data.size(); ++i) s.data.data()[i] = static_cast<float>(level(g)) * 0.37f;
    for (long i = 0; i < t.data.size(); ++i) t.data.data()[i] = static_cast<float>(level(g)) * 0.37f;
    const auto one = knn_match(s, t, 3, 1);
    for (const int threads : {2, 3}) {
      const auto many = knn_match(s, t, 3, threads);
      REQUIRE(many.size() == one.size());
      size_t differ = 0;
      for (size_t i = 0; i < one.size(); ++i) {
        REQUIRE(many[i].size() == one[i].size());
        for (size_t k = 0; k < one[i].size(); ++k)
          differ += many[i][k].target != one[i][k].target ||
                    std::memcmp(&many[i][k].distance, &one[i][k].distance, sizeof(float)) != 0;
      }
      INFO("dim " << dim << ", " << threads << " threads");
      CHECK(differ == 0);
    }
  }
}

// The kernel sums q.r one multiply and one add at a time (no fused multiply-add),
// so its AVX2 copy and its baseline copy (SSE2 on x86-64; what a machine without
// AVX2 runs) give the same bits: a result does not depend on the machine's vector
// width. Sizes that are not multiples of the kernel's 16 queries or 4 references.
TEST_CASE("knn_match: the same neighbours and distance bits at every vector width") {
  std::mt19937 g(11);
  std::uniform_int_distribution<int> level(0, 20);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (const bool quantised : {true, false})
    for (const int dim : {3, 33, 352}) {
      Descriptors s, t;
      s.data.resize(dim, 533);
      t.data.resize(dim, 1001);
      for (Eigen::MatrixXf* m : {&s.data, &t.data})
        for (long i = 0; i < m->size(); ++i)
          m->data()[i] = quantised ? static_cast<float>(level(g)) * 0.37f : normal(g);
      const auto wide = knn_match(s, t, 4, 2);
      detail::allow_wide_kernels(false);
      const auto narrow = knn_match(s, t, 4, 1);
      detail::allow_wide_kernels(true);
      REQUIRE(wide.size() == narrow.size());
      size_t differ = 0, pairs = 0;
      for (size_t i = 0; i < wide.size(); ++i) {
        REQUIRE(wide[i].size() == 4);
        REQUIRE(narrow[i].size() == 4);
        for (size_t k = 0; k < 4; ++k, ++pairs)
          differ += wide[i][k].target != narrow[i][k].target ||
                    std::memcmp(&wide[i][k].distance, &narrow[i][k].distance, sizeof(float)) != 0;
      }
      INFO("dim " << dim << (quantised ? ", quantised" : ", normal") << ": " << differ << " of " << pairs);
      CHECK(differ == 0);
    }
}

// The mutual check's nearest sources come from the forward search's own distance
// bits (the least (distance, source index) per target): the pairs equal brute
// force's mutual nearest neighbours in double on descriptors without near-ties,
// and on quantised ones (many ties) the same pairs at 1, 2 and 3 threads and at
// both vector widths.
TEST_CASE("mutual matching: brute force's mutual pairs, the same at every thread count and vector width") {
  std::mt19937 g(17);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  Descriptors s, t;
  s.data.resize(33, 517);
  t.data.resize(33, 603);
  for (Eigen::MatrixXf* m : {&s.data, &t.data})
    for (long i = 0; i < m->size(); ++i) m->data()[i] = normal(g);
  const Eigen::MatrixXd S = s.data.cast<double>(), T = t.data.cast<double>();
  std::vector<long> fwd(517), back(603);
  for (long i = 0; i < 517; ++i) (T.colwise() - S.col(i)).colwise().squaredNorm().minCoeff(&fwd[static_cast<size_t>(i)]);
  for (long j = 0; j < 603; ++j) (S.colwise() - T.col(j)).colwise().squaredNorm().minCoeff(&back[static_cast<size_t>(j)]);
  std::vector<std::pair<int, int>> expected;
  for (long i = 0; i < 517; ++i)
    if (back[static_cast<size_t>(fwd[static_cast<size_t>(i)])] == i)
      expected.emplace_back(static_cast<int>(i), static_cast<int>(fwd[static_cast<size_t>(i)]));
  MatchOptions o;
  o.mutual = true;
  auto pairs_of = [&](const Descriptors& a, const Descriptors& b, int threads) {
    o.threads = threads;
    std::vector<std::pair<int, int>> out;
    for (const auto& c : match(a, b, o)) out.emplace_back(c.source, c.target);
    return out;
  };
  REQUIRE(expected.size() > 50);
  CHECK(pairs_of(s, t, 1) == expected);
  std::uniform_int_distribution<int> level(0, 3);
  for (Eigen::MatrixXf* m : {&s.data, &t.data})
    for (long i = 0; i < m->size(); ++i) m->data()[i] = static_cast<float>(level(g));
  const auto one = pairs_of(s, t, 1);
  REQUIRE(one.size() > 10);
  CHECK(pairs_of(s, t, 2) == one);
  CHECK(pairs_of(s, t, 3) == one);
  detail::allow_wide_kernels(false);
  const auto narrow = pairs_of(s, t, 2);
  detail::allow_wide_kernels(true);
  CHECK(narrow == one);
}

// The kernel meets only the references within reach of each query's projection
// on the first principal axis (matching.cpp). Its answer must be a full scan's:
// the k least (distance, index) pairs of the kernel's own float distances,
// ((-2 q.r) + |q|^2) + |r|^2 with q.r summed in order, over every reference. The
// case is built to make a too-tight window show: large norms (about 1700) with
// small spreads, so float rounding moves a distance by as much as its size; a
// strong principal axis, so the window prunes; exact duplicates and queries equal
// to references, so ties decide. The mutual pairs must be those of the same
// distances (each target's least (distance, source index)).
// The k least (distance, index) pairs of the kernel's own float distances,
// ((-2 q.r) + |q|^2) + |r|^2 with q.r summed in order over every dimension and
// every reference, and the mutual pairs of the same distances (each target's
// least (distance, source index)): what knn_match and match must return, to the
// bit, at both vector widths and at 1 and 2 threads. Returns the mutual pairs' count.
static size_t check_full_scan(const Descriptors& s, const Descriptors& t, int k) {
  const long dim = s.data.rows(), ns = s.data.cols(), nt = t.data.cols();
  const Eigen::VectorXf sn = s.data.colwise().squaredNorm().transpose(), tn = t.data.colwise().squaredNorm().transpose();
  auto distance = [&](long i, long j) {
    float dot = 0;
    for (long d = 0; d < dim; ++d) dot += s.data(d, i) * t.data(d, j);
    const float v = (-2.0f * dot + sn[i]) + tn[j];
    return v > 0 ? v : 0.0f;
  };
  std::vector<std::vector<std::pair<float, int>>> full(ns);
  std::vector<std::pair<float, int>> least(nt, {std::numeric_limits<float>::infinity(), -1});
  for (long i = 0; i < ns; ++i) {
    auto& row = full[static_cast<size_t>(i)];
    for (long j = 0; j < nt; ++j) {
      const float d = distance(i, j);
      row.emplace_back(d, static_cast<int>(j));
      auto& l = least[static_cast<size_t>(j)];
      if (l.second < 0 || std::make_pair(d, static_cast<int>(i)) < l) l = {d, static_cast<int>(i)};
    }
    std::partial_sort(row.begin(), row.begin() + k, row.end());
    row.resize(k);
  }
  std::vector<std::pair<int, int>> mutual;
  for (long i = 0; i < ns; ++i)
    if (least[static_cast<size_t>(full[static_cast<size_t>(i)][0].second)].second == i)
      mutual.emplace_back(static_cast<int>(i), full[static_cast<size_t>(i)][0].second);
  MatchOptions o;
  o.mutual = true;
  for (const bool wide : {true, false})
    for (const int threads : {1, 2}) {
      detail::allow_wide_kernels(wide);
      const auto got = knn_match(s, t, k, threads);
      o.threads = threads;
      std::vector<std::pair<int, int>> pairs;
      for (const auto& c : match(s, t, o)) pairs.emplace_back(c.source, c.target);
      detail::allow_wide_kernels(true);
      size_t differ = 0;
      for (long i = 0; i < ns; ++i)
        for (int m = 0; m < k; ++m) {
          const auto& c = got[static_cast<size_t>(i)][static_cast<size_t>(m)];
          const float want = std::sqrt(full[static_cast<size_t>(i)][static_cast<size_t>(m)].first);
          differ += c.target != full[static_cast<size_t>(i)][static_cast<size_t>(m)].second ||
                    std::memcmp(&c.distance, &want, sizeof want) != 0;
        }
      INFO((wide ? "wide" : "baseline") << ", " << threads << " threads");
      CHECK(differ == 0);
      CHECK(pairs == mutual);
    }
  return mutual.size();
}

TEST_CASE("knn_match's projection window: a full scan's answer on the kernel's own distances") {
  std::mt19937 g(23);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  const long dim = 33, ns = 700, nt = 900;
  Eigen::VectorXf base(dim), axis(dim);
  for (long d = 0; d < dim; ++d) base[d] = 300.0f + 10.0f * normal(g), axis[d] = normal(g);
  axis.normalize();
  Descriptors s, t;
  s.data.resize(dim, ns);
  t.data.resize(dim, nt);
  for (Eigen::MatrixXf* m : {&s.data, &t.data})
    for (long c = 0; c < m->cols(); ++c) {
      const float along = 3.0f * normal(g);
      for (long d = 0; d < dim; ++d) (*m)(d, c) = base[d] + along * axis[d] + 0.05f * normal(g);
    }
  for (long c = 0; c < nt / 3; ++c) t.data.col(nt - 1 - c) = t.data.col(c);  // duplicate references
  for (long c = 0; c < ns / 4; ++c) s.data.col(c) = t.data.col(3 * c);       // queries equal to references
  s.valid.assign(ns, true);
  t.valid.assign(nt, true);
  CHECK(check_full_scan(s, t, 3) > 20);
}

// Mostly zero descriptors (SHOT's 352 bins are 75 % zeros on a capture) take the
// kernel's sparse path, which skips the references' zero entries: the same bits
// as the dense sum. Queries have negative entries too (their products with a
// zero are -0), some columns are all zero, some references repeat.
TEST_CASE("knn_match on mostly zero descriptors: a full scan's answer on the kernel's own distances") {
  std::mt19937 g(29);
  std::uniform_real_distribution<float> value(0.0f, 1.0f);
  const long dim = 352, ns = 400, nt = 600;
  Descriptors s, t;
  s.data = Eigen::MatrixXf::Zero(dim, ns);
  t.data = Eigen::MatrixXf::Zero(dim, nt);
  for (Eigen::MatrixXf* m : {&s.data, &t.data})
    for (long c = 0; c < m->cols(); ++c) {
      const long block = static_cast<long>(value(g) * 8);  // neighbouring columns share some blocks
      for (long d = 0; d < dim; ++d)
        if (value(g) < (d / 44 == block ? 0.6f : 0.1f)) (*m)(d, c) = value(g) * (m == &s.data && value(g) < 0.2f ? -1.0f : 1.0f);
    }
  for (long c = 0; c < 5; ++c) t.data.col(c).setZero(), s.data.col(ns - 1 - c).setZero();  // empty columns
  for (long c = 0; c < nt / 4; ++c) t.data.col(nt - 1 - c) = t.data.col(10 + c);            // duplicate references
  for (long c = 0; c < ns / 5; ++c) s.data.col(c) = t.data.col(2 * c + 7);                   // queries equal to references
  s.valid.assign(ns, true);
  t.valid.assign(nt, true);
  const double zeros = (t.data.array() == 0.0f).cast<double>().mean();
  INFO("zero fraction of the references " << zeros);
  REQUIRE(zeros > 0.6);  // the sparse path: more than half zero
  CHECK(check_full_scan(s, t, 5) > 20);
}
