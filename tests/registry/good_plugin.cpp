// A minimal valid filter plugin that records nothing: returns its input.
#include "reglab/plugin.hpp"

namespace {
class PassThrough : public reglab::Filter {
 public:
  explicit PassThrough(const reglab::Params& p) : scale_(p.real("scale")) {}
  reglab::Frame apply(const reglab::Frame& f) const override {
    reglab::Frame out = f;
    out.id = f.id + "+pass";
    (void)scale_;
    return out;
  }

 private:
  double scale_;
};
}  // namespace

REGLAB_PLUGIN(PassThrough, "test_pass_through", "0.1.0", "test filter that returns its input",
              {reglab::p_double("scale", 1.0, 0.0, 10.0, "unused")})
