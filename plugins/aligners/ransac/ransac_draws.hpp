#pragma once
// The random numbers of one RANSAC iteration. Each iteration has a generator of
// its own, std::mt19937_64 seeded from (seed, iteration), so a result does not
// depend on the thread count. An iteration reads only a handful of numbers, but
// std::mt19937_64 computes its whole state (312 words) when seeded and twists all
// of it before its first output: on a small pair that was most of the hypothesis
// loop's time.
//
// FirstDraws gives the same numbers, bit for bit, from the words they depend on:
// output i (i < 156) of the twist reads state words i, i + 1 and i + 156 only, so
// the first outputs need the seeding recurrence up to word i + 156 and no twist.
// From output 156 on it hands over to a full std::mt19937_64. Header-only: the
// ransac plugin draws with it; tests/aligners checks it against the standard
// engine, directly and through std::uniform_int_distribution.
//
// The seeding recurrence is one chain of dependent multiplications (about 160
// of them before the first output): seed_together() runs the chains of several
// generators side by side, so their multiplications overlap, in registers: it
// stores only the words the first outputs read (the first few, and those from
// 156 on), not the 150 between (issue 20: the chain went through memory, a
// store and a load per word). A later output that reads an unstored word
// computes it again from the last stored one. The same words.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <random>

namespace reglab::ransac {

class FirstDraws {
 public:
  using result_type = std::uint64_t;
  static constexpr result_type min() { return std::mt19937_64::min(); }
  static constexpr result_type max() { return std::mt19937_64::max(); }

  explicit FirstDraws(result_type seed = std::mt19937_64::default_seed) { reset(seed); }

  // As if constructed with `seed` (no copy of the state arrays).
  void reset(result_type seed) {
    seed_ = seed;
    x_[0] = seed;
    low_ = 1, top_ = 0, next_ = 0;
    full_.reset();
  }

  // Seeds the words the first `outputs` outputs read (at most 156) of each of
  // N new generators, their recurrences interleaved: what their first outputs
  // would compute one generator after the other, without waiting on each
  // multiplication.
  template <std::size_t N>
  static void seed_together(const std::array<FirstDraws*, N>& g, std::size_t outputs) {
    // output i reads words i, i + 1 and i + kM
    const std::size_t lows = std::min(outputs + 1, kM), tops = kM + std::min(outputs, kN - kM);
    if (tops <= kM) return;  // no output: nothing to seed
    std::array<result_type, N> v;
    for (std::size_t j = 0; j < N; ++j) v[j] = g[j]->x_[0];
    std::size_t k = 1;
    for (; k < lows; ++k)
      for (std::size_t j = 0; j < N; ++j) g[j]->x_[k] = v[j] = step(v[j], k);
    for (; k < kM; ++k)
      for (std::size_t j = 0; j < N; ++j) v[j] = step(v[j], k);
    for (; k < tops; ++k)
      for (std::size_t j = 0; j < N; ++j) g[j]->x_[k] = v[j] = step(v[j], k);
    for (FirstDraws* r : g) r->low_ = std::max(r->low_, lows), r->top_ = std::max(r->top_, tops);
  }

  result_type operator()() {
    if (next_ >= kN - kM) {  // past the words the seeding alone decides
      if (!full_) {
        full_.emplace(seed_);
        full_->discard(kN - kM);
      }
      return (*full_)();
    }
    const std::size_t i = next_++;
    // std::mersenne_twister_engine's twist of word i, then its tempering
    const result_type lo = word(i), hi = word(i + 1);
    const result_type y = (lo & kUpper) | (hi & ~kUpper);
    result_type z = word(i + kM) ^ (y >> 1) ^ ((y & 1u) ? kA : 0u);
    z ^= (z >> 29) & 0x5555555555555555ull;
    z ^= (z << 17) & 0x71d67fffeda60000ull;
    z ^= (z << 37) & 0xfff7eee000000000ull;
    z ^= z >> 43;
    return z;
  }

 private:
  static constexpr std::size_t kN = 312, kM = 156;
  static constexpr result_type kA = 0xb5026f5aa96619e9ull;
  static constexpr result_type kUpper = ~result_type{0} << 31;

  // std::mersenne_twister_engine's seeding recurrence: word k from word k - 1
  static result_type step(result_type p, std::size_t k) { return 6364136223846793005ull * (p ^ (p >> 62)) + k; }

  // Seeding word k: words [0, low_) and [kM, top_) are stored (top_ = 0: none
  // from kM yet), those between are computed again when needed.
  result_type word(std::size_t k) {
    if (k < kM) {
      for (; low_ <= k; ++low_) x_[low_] = step(x_[low_ - 1], low_);
      return x_[k];
    }
    if (top_ == 0) {  // the chain from the last low word up to kM, not stored
      result_type v = x_[low_ - 1];
      for (std::size_t j = low_; j < kM; ++j) v = step(v, j);
      x_[kM] = step(v, kM);
      top_ = kM + 1;
    }
    for (; top_ <= k; ++top_) x_[top_] = step(x_[top_ - 1], top_);
    return x_[k];
  }

  result_type seed_ = 0;
  std::array<result_type, kN> x_;
  std::size_t low_ = 1, top_ = 0, next_ = 0;
  std::optional<std::mt19937_64> full_;
};

}  // namespace reglab::ransac
