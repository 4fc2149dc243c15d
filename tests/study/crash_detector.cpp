// A detector for the study engine's tests: `mode: ok` returns every `step`-th
// finite point; `segv` and `abort` crash the process (crash isolation); `wait`
// blocks until `file` exists (a cell that is reliably in progress when a test
// kills the study). Built only in the test tree, loaded with --plugin-path.
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdlib>
#include <filesystem>

#include "reglab/plugin.hpp"

namespace {
class CrashDetector : public reglab::Detector {
 public:
  explicit CrashDetector(const reglab::Params& p)
      : mode_(p.str("mode")), step_(static_cast<size_t>(p.integer("step"))), file_(p.str("file")) {}
  reglab::Keypoints detect(const reglab::Frame& f) const override {
    if (mode_ == "segv") std::raise(SIGSEGV);
    if (mode_ == "abort") std::abort();
    if (mode_ == "wait")
      while (!std::filesystem::exists(file_)) ::usleep(20000);  // a gate, not a timing
    reglab::Keypoints k;
    const auto& pts = f.cloud->points;
    size_t seen = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!std::isfinite(pts[i].x)) continue;
      if (seen++ % step_ != 0) continue;
      k.indices.push_back(static_cast<int>(i));
      k.positions.emplace_back(pts[i].x, pts[i].y, pts[i].z);
      k.scores.push_back(1.0f);
    }
    return k;
  }

 private:
  std::string mode_;
  size_t step_;
  std::string file_;
};
}  // namespace

REGLAB_PLUGIN(CrashDetector, "test_crash", "0.1.0", "test detector: every step-th point, or a crash on demand",
              {reglab::p_enum("mode", "ok", {"ok", "segv", "abort", "wait"}, "what detect() does"),
               reglab::p_int("step", 50, 1, 1e9, "keep every step-th finite point"),
               reglab::p_string("file", "", "wait: block until this file exists")})
