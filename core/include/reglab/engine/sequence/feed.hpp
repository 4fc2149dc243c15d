#pragma once
// The frame feed: reads the source one view at a time and prepares each
// (preprocess, coarse copy, key points, descriptors), the part of a view that needs
// nothing from the views before it but the sequence's one resolution, which view 0
// fixes. With a thread budget of two or more it prepares view k+1 on a thread of
// its own while view k registers, each on half of the budget.
#include <future>
#include <memory>
#include <optional>

#include "reglab/interfaces.hpp"
#include "reglab/engine/sequence/pipelines.hpp"
#include "reglab/engine/sequence/result.hpp"

namespace reglab {

// One view read and prepared: its record (index, id, timestamp, truth, points and
// the reading and preparation seconds) and the prepared frame.
struct IncomingView {
  ViewRecord view;
  PreparedFrame prepared;
};

// What preparing a view needs, copied into each read-ahead job: the read-ahead
// thread shares nothing with the caller but the source (which only the feed reads)
// and the two const pipelines.
struct FeedSettings {
  const Pipeline* pipeline = nullptr;  // preprocesses (and coarsens, for the coarse resolution)
  const Pipeline* features = nullptr;  // prepares for the odometry: SequencePipelines::odometry()
  bool has_coarse = false, coarse_odometry = false;
  size_t max_frames = 0;               // 0 = the whole source
  double resolution_m = 0;             // SequenceOptions::resolution_m: 0 = view 0's
  double resolution = 0, coarse_resolution = 0;  // fixed when view 0 is read
};

class FrameFeed {
 public:
  // `source` must outlive the feed, and nothing else may read it meanwhile.
  FrameFeed(Source& source, const SequencePipelines& pipelines, const SequenceOptions& options);
  ~FrameFeed();
  FrameFeed(const FrameFeed&) = delete;
  FrameFeed& operator=(const FrameFeed&) = delete;

  // The next view: the one prefetch() started, else read and prepared now; view 0
  // always now, fixing resolution() and coarse_resolution(). nullopt at the end of
  // the source or after max_frames. Throws InputError for a view without points
  // (naming it), and what reading or preparing threw.
  std::optional<IncomingView> read();
  // Starts preparing the next view on the read-ahead thread (when ahead()).
  void prefetch();
  bool ahead() const { return ahead_; }
  // the budgets of the two halves (ahead() only): registration on the caller's thread
  int registration_budget() const;
  double resolution() const { return settings_.resolution; }
  double coarse_resolution() const { return settings_.coarse_resolution; }
  const FeedSettings& settings() const { return settings_; }

  // Reads view k of `source` and prepares it with `settings`; view 0 fixes
  // settings.resolution and settings.coarse_resolution.
  static std::optional<IncomingView> read_view(Source& source, size_t k, FeedSettings& settings);

 private:
  class AheadThread;
  Source& source_;
  FeedSettings settings_;
  int budget_ = 1;
  bool ahead_ = false;
  size_t next_ = 0;
  std::optional<std::future<std::optional<IncomingView>>> pending_;
  std::unique_ptr<AheadThread> worker_;  // last: stopped (after its job) before the rest goes
};

}  // namespace reglab
