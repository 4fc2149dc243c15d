#include "max_clique.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>

namespace gnc_tls {

namespace {

using Clock = std::chrono::steady_clock;
using Word = uint64_t;

inline bool test(const Word* row, size_t j) { return (row[j >> 6] >> (j & 63)) & 1u; }
inline void set(Word* row, size_t j) { row[j >> 6] |= Word(1) << (j & 63); }
inline void reset(Word* row, size_t j) { row[j >> 6] &= ~(Word(1) << (j & 63)); }

// A square bit matrix: row i holds the neighbours of vertex i.
struct BitGraph {
  size_t n = 0, words = 0;
  std::vector<Word> bits;
  explicit BitGraph(size_t n_) : n(n_), words((n_ + 63) / 64), bits(n_ * words, 0) {}
  Word* row(size_t i) { return bits.data() + i * words; }
  const Word* row(size_t i) const { return bits.data() + i * words; }
};

// Calls f(j) for every set bit j of a row, ascending.
template <class F>
void for_each_bit(const Word* row, size_t words, F&& f) {
  for (size_t w = 0; w < words; ++w)
    for (Word x = row[w]; x; x &= x - 1) f(w * 64 + static_cast<size_t>(__builtin_ctzll(x)));
}

struct Deadline {
  Clock::time_point end;
  bool expired() const { return Clock::now() > end; }
};

// Core numbers and the degeneracy order (Batagelj and Zaversnik 2003):
// position[v] is v's place in the order in which the peeling removes vertices.
void core_decomposition(const BitGraph& g, std::vector<int>& core, std::vector<size_t>& position) {
  const size_t n = g.n;
  std::vector<int> degree(n);
  int max_degree = 0;
  for (size_t v = 0; v < n; ++v) {
    int d = 0;
    for (size_t w = 0; w < g.words; ++w) d += __builtin_popcountll(g.row(v)[w]);
    degree[v] = d;
    max_degree = std::max(max_degree, d);
  }
  std::vector<size_t> bin(static_cast<size_t>(max_degree) + 1, 0), order(n);
  position.assign(n, 0);
  for (size_t v = 0; v < n; ++v) ++bin[static_cast<size_t>(degree[v])];
  size_t start = 0;
  for (auto& b : bin) {
    const size_t count = b;
    b = start;
    start += count;
  }
  for (size_t v = 0; v < n; ++v) {
    position[v] = bin[static_cast<size_t>(degree[v])]++;
    order[position[v]] = v;
  }
  for (size_t d = bin.size() - 1; d > 0; --d) bin[d] = bin[d - 1];
  if (!bin.empty()) bin[0] = 0;
  for (size_t i = 0; i < n; ++i) {
    const size_t v = order[i];
    for_each_bit(g.row(v), g.words, [&](size_t u) {
      if (degree[u] <= degree[v]) return;
      const size_t du = static_cast<size_t>(degree[u]);
      const size_t pu = position[u], pw = bin[du];
      const size_t w = order[pw];
      if (u != w) {
        position[u] = pw, order[pu] = w;
        position[w] = pu, order[pw] = u;
      }
      ++bin[du];
      --degree[u];
    });
  }
  core = degree;
}

// Branch and bound on one vertex's candidate set, as a local bit graph.
class LocalSearch {
 public:
  LocalSearch(const BitGraph& g, const Deadline& deadline, long& nodes) : g_(g), deadline_(deadline), nodes_(nodes) {}
  bool timed_out() const { return timed_out_; }

  // Largest clique through `current` (already a clique) within the `candidates`
  // (all adjacent to every member of it); improves `best`.
  void run(const std::vector<int>& candidates, std::vector<int>& current, std::vector<int>& best) {
    cand_ = candidates;
    local_ = BitGraph(cand_.size());
    for (size_t a = 0; a < cand_.size(); ++a)
      for (size_t b = 0; b < cand_.size(); ++b)
        if (a != b && test(g_.row(static_cast<size_t>(cand_[a])), static_cast<size_t>(cand_[b]))) set(local_.row(a), b);
    std::vector<Word> all(local_.words, 0);
    for (size_t a = 0; a < cand_.size(); ++a) set(all.data(), a);
    expand(all, current, best);
  }

 private:
  void expand(std::vector<Word> P, std::vector<int>& current, std::vector<int>& best) {
    if (timed_out_ || (++nodes_ % 1024 == 0 && deadline_.expired())) {
      timed_out_ = true;
      return;
    }
    // greedy colouring: colour[k] bounds the clique size within order[0..k]
    std::vector<size_t> order;
    std::vector<int> colour;
    std::vector<Word> uncoloured = P, Q(P.size());
    int c = 0;
    while (std::any_of(uncoloured.begin(), uncoloured.end(), [](Word w) { return w != 0; })) {
      ++c;
      Q = uncoloured;
      for (size_t w = 0; w < Q.size(); ++w)
        while (Q[w]) {
          const size_t v = w * 64 + static_cast<size_t>(__builtin_ctzll(Q[w]));
          reset(uncoloured.data(), v);
          reset(Q.data(), v);
          const Word* adj = local_.row(v);
          for (size_t k = w; k < Q.size(); ++k) Q[k] &= ~adj[k];
          order.push_back(v);
          colour.push_back(c);
        }
    }
    for (size_t k = order.size(); k-- > 0;) {
      if (current.size() + static_cast<size_t>(colour[k]) <= best.size()) return;
      const size_t v = order[k];
      current.push_back(cand_[v]);
      std::vector<Word> next(P.size());
      const Word* adj = local_.row(v);
      bool empty = true;
      for (size_t w = 0; w < P.size(); ++w) empty &= (next[w] = P[w] & adj[w]) == 0;
      if (empty) {
        if (current.size() > best.size()) best = current;
      } else {
        expand(std::move(next), current, best);
      }
      current.pop_back();
      if (timed_out_) return;
      reset(P.data(), v);
    }
  }

  const BitGraph& g_;
  const Deadline& deadline_;
  long& nodes_;
  std::vector<int> cand_;
  BitGraph local_{0};
  bool timed_out_ = false;
};

// Greedy cliques from the highest-core vertices: a first lower bound.
std::vector<int> greedy_clique(const BitGraph& g, const std::vector<int>& core) {
  std::vector<int> by_core(g.n);
  for (size_t v = 0; v < g.n; ++v) by_core[v] = static_cast<int>(v);
  std::stable_sort(by_core.begin(), by_core.end(), [&](int a, int b) { return core[static_cast<size_t>(a)] > core[static_cast<size_t>(b)]; });
  std::vector<int> best;
  const size_t tries = std::min<size_t>(g.n, 64);
  for (size_t t = 0; t < tries; ++t) {
    const size_t v = static_cast<size_t>(by_core[t]);
    if (static_cast<size_t>(core[v]) + 1 <= best.size()) break;
    std::vector<int> neighbours;
    for_each_bit(g.row(v), g.words, [&](size_t u) { neighbours.push_back(static_cast<int>(u)); });
    std::stable_sort(neighbours.begin(), neighbours.end(),
                     [&](int a, int b) { return core[static_cast<size_t>(a)] > core[static_cast<size_t>(b)]; });
    std::vector<int> clique{static_cast<int>(v)};
    for (const int u : neighbours)
      if (std::all_of(clique.begin(), clique.end(), [&](int m) { return test(g.row(static_cast<size_t>(u)), static_cast<size_t>(m)); }))
        clique.push_back(u);
    if (clique.size() > best.size()) best = std::move(clique);
  }
  return best;
}

}  // namespace

CliqueResult max_consistent_clique(const std::vector<Eigen::Vector3d>& p, const std::vector<Eigen::Vector3d>& q,
                                   double tolerance, long max_vertices, double time_budget_s, int threads) {
  CliqueResult r;
  const size_t n = p.size();
  const auto started = Clock::now();
  const Deadline deadline{started + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(time_budget_s))};
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - started).count(); };
  if (static_cast<long>(n) > max_vertices) {
    r.reason = "the max-clique pre-filter gave up: " + std::to_string(n) +
               " correspondences exceed max_clique_correspondences (" + std::to_string(max_vertices) + ")";
    return r;
  }
  BitGraph g(n);
  std::atomic<bool> late{false};
#pragma omp parallel for num_threads(std::max(1, threads)) schedule(dynamic, 16)
  for (long i = 0; i < static_cast<long>(n); ++i) {
    if (late.load(std::memory_order_relaxed)) continue;
    if (i % 64 == 0 && deadline.expired()) late = true;
    Word* row = g.row(static_cast<size_t>(i));
    for (size_t j = 0; j < n; ++j) {
      if (j == static_cast<size_t>(i)) continue;
      const double dp = (p[static_cast<size_t>(i)] - p[j]).norm(), dq = (q[static_cast<size_t>(i)] - q[j]).norm();
      if (std::abs(dp - dq) <= tolerance) set(row, j);
    }
  }
  auto timeout = [&](const std::string& stage) {
    r.reason = "the max-clique pre-filter gave up: max_clique_time_s (" + std::to_string(time_budget_s) +
               " s) ran out " + stage + " (" + std::to_string(n) + " correspondences, " + std::to_string(elapsed()) +
               " s)";
    r.clique.clear();
    return r;
  };
  if (late) return timeout("while building the consistency graph");
  for (const Word w : g.bits) r.edges += __builtin_popcountll(w);
  r.edges /= 2;
  std::vector<int> core;
  std::vector<size_t> position;
  core_decomposition(g, core, position);
  std::vector<int> best = greedy_clique(g, core);
  // Every vertex with its later neighbours (in the peeling order): each clique is
  // searched once, from its earliest-peeled member; high cores first.
  std::vector<size_t> order(n);
  for (size_t v = 0; v < n; ++v) order[position[v]] = v;
  LocalSearch search(g, deadline, r.nodes);
  for (size_t k = n; k-- > 0;) {
    const size_t v = order[k];
    if (static_cast<size_t>(core[v]) + 1 <= best.size()) continue;
    std::vector<int> candidates;
    for_each_bit(g.row(v), g.words, [&](size_t u) {
      if (position[u] > position[v] && static_cast<size_t>(core[u]) >= best.size()) candidates.push_back(static_cast<int>(u));
    });
    if (candidates.size() + 1 <= best.size()) continue;
    std::vector<int> current{static_cast<int>(v)};
    search.run(candidates, current, best);
    if (search.timed_out() || deadline.expired()) return timeout("during the clique search");
  }
  std::sort(best.begin(), best.end());
  r.clique = std::move(best);
  r.complete = true;
  return r;
}

}  // namespace gnc_tls
