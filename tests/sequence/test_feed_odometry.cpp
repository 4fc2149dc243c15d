// The frame feed (read-ahead, one resolution from view 0) and the two odometries
// behind one interface, each step's record and edge, on a synthetic room seen
// from a camera moving 4 cm and 2 degrees per view.
#include <atomic>

#include "reglab/cloud.hpp"
#include "reglab/errors.hpp"
#include "reglab/metrics.hpp"
#include "reglab/engine/sequence/feed.hpp"
#include "reglab/engine/sequence/odometry.hpp"
#include "reglab/synthetic.hpp"
#include "reglab/threads.hpp"
#include "test_support.hpp"

using namespace reglab;
using Catch::Matchers::Contains;

namespace {
const Eigen::Vector3d kZ = Eigen::Vector3d::UnitZ();

// view k: the scene seen from T_world_frame(k), a 4 cm, 2 degree step per view
Eigen::Isometry3d truth(size_t k) { return make_transform(2.0 * static_cast<double>(k), kZ, {0.04 * static_cast<double>(k), 0, 0}); }

class ScriptedSource : public Source {
 public:
  explicit ScriptedSource(std::vector<Frame> frames) : frames_(std::move(frames)) {}
  std::optional<Frame> next() override {
    ++reads;
    if (next_ == frames_.size()) return std::nullopt;
    return frames_[next_++];
  }
  std::optional<size_t> size() const override { return frames_.size(); }
  std::atomic<int> reads{0};

 private:
  std::vector<Frame> frames_;
  size_t next_ = 0;
};

std::vector<Frame> room_views(size_t n) {
  const Cloud::Ptr scene = make_synthetic_scene({0.01});
  std::vector<Frame> frames;
  for (size_t k = 0; k < n; ++k) {
    Frame f = test::frame_of(transformed(*scene, truth(k).inverse()), "v" + std::to_string(k));
    f.T_world_frame = truth(k);
    frames.push_back(f);
  }
  return frames;
}

Pipeline refiner_pipeline(Registry& registry) {
  const std::string file = test::temp_dir("sequence_parts") + "/refiner.yaml";
  test::write_file(file, "reglab: 1\nname: parts-refiner\npreprocess:\n  - voxel_grid: {leaf: 2cm}\n"
                         "  - normals: {radius: 3res}\n"
                         "refiner: {icp_point_to_plane: {max_correspondence_distance: 3res, max_iterations: 50}}\n");
  return Pipeline(load_pipeline(file, registry), registry);
}

SequenceOptions without_loops() {
  SequenceOptions o;
  o.loop_closure = false;
  return o;
}

// What a feed test builds a FrameFeed from: the refiner pipeline, loop closure off.
struct FeedSetup {
  Registry registry = test::registry();
  Pipeline pipeline = refiner_pipeline(registry);
  SequenceOptions o = without_loops();
  SequencePipelines pipelines{pipeline, registry, o};
};

std::vector<IncomingView> read_all(FrameFeed& feed) {
  std::vector<IncomingView> out;
  for (auto v = feed.read(); v; v = feed.read()) {
    feed.prefetch();
    out.push_back(std::move(*v));
  }
  return out;
}
}  // namespace

TEST_CASE("the frame feed prepares every view against view 0's resolution, read ahead or not, and stops at max_frames") {
  const FeedSetup setup;
  const auto& [registry, pipeline, o, pipelines] = setup;
  const std::vector<Frame> frames = room_views(3);
  ThreadBudget budget(2);
  auto run = [&](bool ahead, size_t max_frames, double resolution_m) {
    SequenceOptions p = o;
    p.prepare_ahead = ahead;
    p.max_frames = max_frames;
    p.resolution_m = resolution_m;
    ScriptedSource source(frames);
    FrameFeed feed(source, pipelines, p);
    CHECK(feed.ahead() == ahead);
    auto views = read_all(feed);
    return std::make_tuple(std::move(views), feed.resolution(), source.reads.load());
  };
  auto [sequential, res, reads] = run(false, 0, 0);
  REQUIRE(sequential.size() == 3);
  CHECK(reads == 4);  // the last read finds the end
  CHECK(res == pipeline.preprocess(frames[0]).resolution);
  for (size_t k = 0; k < 3; ++k) {
    INFO("view " << k);
    CHECK(sequential[k].view.index == k);
    CHECK(sequential[k].view.id == "v" + std::to_string(k));
    CHECK(sequential[k].view.truth->matrix() == truth(k).matrix());
    CHECK(sequential[k].prepared.frame.resolution == res);  // view 0's, for every view
    CHECK(sequential[k].view.points == sequential[k].prepared.frame.cloud->size());
  }
  auto [ahead, res_ahead, reads_ahead] = run(true, 0, 0);
  REQUIRE(ahead.size() == 3);
  CHECK(res_ahead == res);
  for (size_t k = 0; k < 3; ++k) {
    const Cloud& a = *sequential[k].prepared.frame.cloud;
    const Cloud& b = *ahead[k].prepared.frame.cloud;
    REQUIRE(a.size() == b.size());
    bool same = true;
    for (size_t i = 0; i < a.size(); ++i)
      same &= a.points[i].getVector3fMap() == b.points[i].getVector3fMap() &&
              a.points[i].getNormalVector3fMap() == b.points[i].getNormalVector3fMap();
    CHECK(same);  // bit-identical
  }
  auto [two, res_given, reads_two] = run(true, 2, 0.05);
  CHECK(two.size() == 2);
  CHECK(reads_two == 2);  // max_frames stops before reading a third
  CHECK(res_given == 0.05);
  CHECK(two[1].prepared.frame.resolution == 0.05);
}

TEST_CASE("the frame feed names an empty view, also when the read-ahead thread met it") {
  Registry registry = test::registry();
  const Pipeline pipeline = refiner_pipeline(registry);
  SequenceOptions o;
  const SequencePipelines pipelines(pipeline, registry, o);
  std::vector<Frame> frames = room_views(1);
  frames.push_back(test::frame_of(std::make_shared<Cloud>(), "empty"));
  ThreadBudget budget(2);
  ScriptedSource source(frames);
  FrameFeed feed(source, pipelines, o);
  REQUIRE(feed.ahead());
  REQUIRE(feed.read());
  feed.prefetch();
  CHECK_THROWS_WITH(feed.read(), Contains("frame 1 ('empty') has no points"));
}

// The free-space check (reglab/engine/free_space.hpp) needs each view's camera,
// which only the raw organized frame has: the feed takes it before preprocessing.
TEST_CASE("the frame feed keeps an organized view's camera for the free-space check, none for an unorganized one") {
  const FeedSetup setup;
  const auto& [registry, pipeline, o, pipelines] = setup;
  std::vector<Frame> frames;
  for (const char* name : {"capture0001", "capture0002"})
    frames.push_back(test::frame_of(load_cloud(test::data_file(std::string("pcl-pairwise/") + name + ".pcd")), name));
  frames.push_back(room_views(1).front());
  ThreadBudget budget(2);
  ScriptedSource source(frames);
  FrameFeed feed(source, pipelines, o);
  const auto views = read_all(feed);
  REQUIRE(views.size() == 3);
  for (size_t k = 0; k < 2; ++k) {
    INFO("view " << k);
    REQUIRE(views[k].prepared.view);
    CHECK(views[k].prepared.view->width == 640);
    CHECK(views[k].prepared.view->height == 480);
    // the preprocessed cloud is no image any more: the view is the raw frame's
    CHECK(views[k].prepared.frame.cloud->height == 1);
  }
  CHECK_FALSE(views[2].prepared.view);
}

TEST_CASE("frame-to-frame and frame-to-model odometry register each step within 2 mm and 0.1 degree, or fail onto the guess") {
  Registry registry = test::registry();
  const Pipeline pipeline = refiner_pipeline(registry);
  const auto mode = GENERATE(OdometryMode::FrameToFrame, OdometryMode::FrameToModel);
  SequenceOptions o;
  o.odometry = mode;
  o.guess = MotionGuess::ConstantVelocity;
  const SequencePipelines pipelines(pipeline, registry, o);
  std::vector<Frame> frames = room_views(3);
  // view 3 comes from far away (5 m up): nothing registers it
  Frame far = test::frame_of(transformed(*make_synthetic_scene({0.01}), make_transform(0, kZ, {0, 0, 5})), "far");
  frames.push_back(far);
  ScriptedSource source(frames);
  FrameFeed feed(source, pipelines, o);
  std::vector<ViewRecord> views;
  auto first = feed.read();
  REQUIRE(first);
  const double max_corr = pipelines.max_correspondence(feed.resolution());
  CHECK(max_corr == Approx(3 * feed.resolution()));
  const auto odometry = make_odometry(pipelines, o, feed.resolution(), max_corr);
  first->view.odometry = truth(0);
  odometry->start(std::move(first->prepared), truth(0));
  views.push_back(first->view);
  for (size_t k = 1; k < 4; ++k) {
    auto in = feed.read();
    REQUIRE(in);
    const MotionPrior prior = motion_prior(views, o.guess);
    const OdometryStep s = odometry->step(std::move(in->prepared), prior);
    INFO("view " << k << ": " << s.reason);
    CHECK(s.edge.target == k - 1);
    CHECK(s.edge.source == k);
    CHECK(s.edge.kind == EdgeKind::Odometry);
    CHECK(s.edge.T_target_source.matrix() == s.T_previous_view.matrix());
    CHECK(odometry->latest().frame.id == in->view.id);
    if (k < 3) {
      CHECK(s.registered);
      CHECK(s.fitness > 0.9);
      const Eigen::Isometry3d expected = truth(k - 1).inverse() * truth(k);
      CHECK(translation_error_m(s.T_previous_view, expected) < 0.002);
      CHECK(rotation_error_deg(s.T_previous_view, expected) < 0.1);
      CHECK(s.edge.strength == 1);
      CHECK(s.edge.note == "registered");
      CHECK(s.edge.information(3, 3) > 100);  // pairs, not the guess's identity
      CHECK_FALSE(s.coarse_fallback);
      CHECK(s.refine_s > 0);
    } else {
      // failed: the constant-velocity guess, a weak edge, the reason recorded
      CHECK_FALSE(s.registered);
      CHECK(s.T_previous_view.matrix() == prior.velocity.matrix());
      CHECK(s.edge.strength == 1e-3);
      CHECK(s.edge.information == Matrix6d::Identity());
      CHECK_THAT(s.edge.note, Contains("constant-velocity guess: " + s.reason));
      CHECK_FALSE(s.reason.empty());
      if (mode == OdometryMode::FrameToModel) CHECK(s.reason == "the model has no points where the view is predicted");
    }
    ViewRecord v = in->view;
    v.odometry = prior.last * s.T_previous_view;
    views.push_back(v);
  }
  if (mode == OdometryMode::FrameToModel) {
    const auto& model = dynamic_cast<const FrameToModelOdometry&>(*odometry).model();
    CHECK(model.size() > 1000);
  }
}
