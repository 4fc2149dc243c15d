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
// generators side by side, so their multiplications overlap. The same words.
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

  explicit FirstDraws(result_type seed) : seed_(seed) { x_[0] = seed; }

  // Seeds the words the first `outputs` outputs read (at most 156) of each of
  // N new generators, their recurrences interleaved: what their first outputs
  // would compute one generator after the other, without waiting on each
  // multiplication.
  template <std::size_t N>
  static void seed_together(const std::array<FirstDraws*, N>& g, std::size_t outputs) {
    const std::size_t words = std::min(outputs, kN - kM) + kM;  // output i reads words up to i + kM
    for (std::size_t k = 1; k < words; ++k)
      for (std::size_t j = 0; j < N; ++j) {
        const result_type p = g[j]->x_[k - 1];
        g[j]->x_[k] = 6364136223846793005ull * (p ^ (p >> 62)) + k;
      }
    for (FirstDraws* r : g) r->seeded_ = std::max(r->seeded_, words);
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
    seed_words(i + kM + 1);
    // std::mersenne_twister_engine's twist of word i, then its tempering
    const result_type y = (x_[i] & kUpper) | (x_[i + 1] & ~kUpper);
    result_type z = x_[i + kM] ^ (y >> 1) ^ ((y & 1u) ? kA : 0u);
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

  // The seeding recurrence of std::mersenne_twister_engine, words [seeded_, n).
  void seed_words(std::size_t n) {
    for (; seeded_ < n; ++seeded_) {
      const result_type p = x_[seeded_ - 1];
      x_[seeded_] = 6364136223846793005ull * (p ^ (p >> 62)) + seeded_;
    }
  }

  result_type seed_;
  std::array<result_type, kN> x_;
  std::size_t seeded_ = 1, next_ = 0;
  std::optional<std::mt19937_64> full_;
};

}  // namespace reglab::ransac
