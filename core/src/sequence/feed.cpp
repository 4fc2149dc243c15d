// The frame feed (reglab/engine/sequence/feed.hpp).
#include "reglab/engine/sequence/feed.hpp"

#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>

#include "../clock.hpp"
#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/threads.hpp"

namespace reglab {

using namespace timing;

// A thread that runs one job at a time with its own thread budget, for the life
// of a sequence. One thread for the whole sequence, not one per view: a new thread
// per view spread the preparations' allocations over malloc's per-thread arenas,
// and the peak memory grew with the sequence length (bench/sequence.sh, MEMORY=1).
class FrameFeed::AheadThread {
 public:
  explicit AheadThread(int threads) : thread_([this, threads] { loop(threads); }) {}
  ~AheadThread() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_one();
    thread_.join();
  }
  AheadThread(const AheadThread&) = delete;
  AheadThread& operator=(const AheadThread&) = delete;

  template <class F>
  auto run(F f) -> std::future<decltype(f())> {
    auto task = std::make_shared<std::packaged_task<decltype(f())()>>(std::move(f));
    auto future = task->get_future();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_ = [task] { (*task)(); };
    }
    cv_.notify_one();
    return future;
  }

 private:
  void loop(int threads) {
    ThreadBudget scope(threads);
    for (;;) {
      std::function<void()> job;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return stop_ || job_; });
        if (!job_) return;  // stopped with nothing queued
        job = std::move(job_);
        job_ = nullptr;
      }
      job();
    }
  }
  std::mutex mutex_;
  std::condition_variable cv_;
  std::function<void()> job_;
  bool stop_ = false;
  std::thread thread_;  // last: started once the members above exist
};

// With a budget of two or more threads, view k+1 is read and prepared while view
// k registers, each on half of the budget: preparation and registration are each
// about half of a view's work, and neither keeps two cores busy on its own (k-d
// tree builds, PCL's serial parts). Results do not depend on it: every stage gives
// the same answer for any thread count (tests/determinism). View 0 is read and
// prepared first, alone (it fixes the resolution the others are prepared with).
FrameFeed::FrameFeed(Source& source, const SequencePipelines& pipelines, const SequenceOptions& o) : source_(source) {
  settings_.pipeline = &pipelines.full();
  settings_.features = &pipelines.odometry();
  settings_.has_coarse = pipelines.has_coarse();
  settings_.coarse_odometry = pipelines.coarse_odometry();
  settings_.max_frames = o.max_frames;
  settings_.resolution_m = o.resolution_m;
  budget_ = thread_budget();
  ahead_ = o.prepare_ahead && budget_ >= 2;
  if (ahead_) worker_ = std::make_unique<AheadThread>(budget_share(budget_, 2, 1));
}

FrameFeed::~FrameFeed() = default;

int FrameFeed::registration_budget() const { return budget_share(budget_, 2, 0); }

std::optional<IncomingView> FrameFeed::read() {
  const size_t k = next_++;
  if (pending_) {
    auto future = std::move(*pending_);
    pending_.reset();
    return future.get();
  }
  return read_view(source_, k, settings_);
}

void FrameFeed::prefetch() {
  if (!ahead_ || pending_ || next_ == 0) return;
  // the job gets the settings by value (view 0 fixed them) and the source, which
  // nothing else reads until read() has waited for the job
  pending_ = worker_->run([settings = settings_, source = &source_, k = next_]() mutable {
    return read_view(*source, k, settings);
  });
}

std::optional<IncomingView> FrameFeed::read_view(Source& source, size_t k, FeedSettings& s) {
  if (s.max_frames && k >= s.max_frames) return std::nullopt;
  const auto ts = Clock::now();
  std::optional<Frame> frame = source.next();
  if (!frame) return std::nullopt;
  IncomingView in;
  ViewRecord& v = in.view;
  v.source_s = seconds_since(ts);
  const auto t0 = Clock::now();
  v.index = k;
  v.id = frame->id.empty() ? std::to_string(k) : frame->id;
  v.timestamp = frame->timestamp;
  v.truth = frame->T_world_frame;
  if (!frame->cloud || count_finite(*frame->cloud) == 0)
    throw InputError("frame " + std::to_string(k) + " ('" + v.id + "') has no points",
                     "remove the empty frame from the sequence or fix its file", {v.id});
  const Frame pre = s.pipeline->preprocess(*frame);
  // the camera's depth image (the free-space check's evidence), from the raw frame
  std::shared_ptr<const DepthView> view = shared_depth_view(*frame);
  frame.reset();
  v.preprocess_s = seconds_since(t0);
  // one resolution for the whole sequence: every pair resolves Nres alike
  if (k == 0) s.resolution = s.resolution_m > 0 ? s.resolution_m : pre.resolution;
  in.prepared = s.features->features(pre, s.resolution, s.coarse_resolution);
  in.prepared.view = std::move(view);
  if (k == 0 && s.has_coarse && !s.pipeline->spec().coarse_preprocess.empty())  // loop candidates use it without coarse odometry
    s.coarse_resolution = s.coarse_odometry ? in.prepared.coarse.resolution : s.pipeline->coarsen(pre).resolution;
  v.preprocess_s += in.prepared.preprocess_s;  // coarse_preprocess
  v.detect_s = in.prepared.detect_s;
  v.describe_s = in.prepared.describe_s;
  v.points = pre.cloud->size();
  return in;
}

}  // namespace reglab
