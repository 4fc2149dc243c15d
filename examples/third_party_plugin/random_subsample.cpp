// Example third-party filter: keeps a seeded random fraction of the points.
// It uses only reglab's public headers; nothing in reglab lists it.
#include <random>

#include "reglab/cloud.hpp"
#include "reglab/plugin.hpp"

namespace {

class RandomSubsample : public reglab::Filter {
 public:
  explicit RandomSubsample(const reglab::Params& p)
      : fraction_(p.real("fraction")), seed_(static_cast<uint64_t>(p.integer("seed"))) {}

  reglab::Frame apply(const reglab::Frame& frame) const override {
    if (!frame.cloud || reglab::count_finite(*frame.cloud) == 0)
      throw reglab::InputError("random_subsample: frame '" + frame.id + "' has no finite points",
                               "check the input cloud");
    std::mt19937_64 rng(seed_);
    std::bernoulli_distribution keep(fraction_);
    auto out = std::make_shared<reglab::Cloud>();
    for (const auto& p : *frame.cloud)
      if (reglab::is_finite(p) && keep(rng)) out->push_back(p);
    out->width = static_cast<uint32_t>(out->size());
    out->height = 1;
    reglab::Frame f = frame;
    f.cloud = out;
    return f;
  }

 private:
  double fraction_;
  uint64_t seed_;
};

}  // namespace

REGLAB_PLUGIN(RandomSubsample, "random_subsample", "1.0.0", "Keeps a seeded random fraction of the points (example)",
              {reglab::p_double("fraction", 0.5, 0.0, 1.0, "fraction of points kept"),
               reglab::p_int("seed", 1, 0, 1e9, "random seed")})
