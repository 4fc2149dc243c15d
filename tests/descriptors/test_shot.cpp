// SHOT / SHOT-colour on generated scenes: valid descriptors, matching a moved copy
// against ground truth, invalid local frames reported as invalid (never NaN) and
// summarised instead of printed per point.
#include <algorithm>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "reglab/cloud.hpp"
#include "reglab/matching.hpp"
#include "reglab/metrics.hpp"
#include "reglab/synthetic.hpp"
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "test_support.hpp"

using namespace reglab;

namespace {

Params shot_params(const std::map<std::string, std::string>& values = {}) {
  return test::registry().require(Kind::Descriptor, "shot").info->params.with(values);
}

std::shared_ptr<Descriptor> shot(const std::map<std::string, std::string>& values = {}) {
  return test::registry().create<Descriptor>("shot", shot_params(values));
}

// Every 7th point as a key point: the same points on a moved copy, so matching
// measures the descriptor and not a detector's repeatability.
Keypoints every_nth(const Frame& f, int n) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(f.cloud->size()); i += n) idx.push_back(i);
  Keypoints k;
  for (int i : idx) {
    k.indices.push_back(i);
    k.positions.push_back((*f.cloud)[static_cast<size_t>(i)].getVector3fMap());
    k.scores.push_back(0);
  }
  return k;
}

Frame scene(double spacing = 0.02, double noise = 0, uint64_t seed = 1) {
  SyntheticSceneOptions o;
  o.spacing = spacing;
  o.noise = noise;
  o.seed = seed;
  return test::frame_of(make_synthetic_scene(o), "scene");
}

void check_columns(const Descriptors& d, long dim, size_t n) {
  REQUIRE(d.dim() == dim);
  REQUIRE(d.size() == static_cast<long>(n));
  REQUIRE(d.valid.size() == n);
  REQUIRE(d.data.allFinite());  // no NaN anywhere, valid or not
  for (long i = 0; i < d.size(); ++i)
    if (!d.valid[static_cast<size_t>(i)]) REQUIRE(d.data.col(i).isZero());
}

// Captures what is written to the process's stderr (where pcl::console prints) while `f` runs.
template <class F>
std::string stderr_of(F f) {
  std::fflush(stderr);
  const std::string path = test::temp_dir("shot_stderr") + "/err.txt";
  std::FILE* file = std::fopen(path.c_str(), "w");
  REQUIRE(file);
  const int saved = dup(fileno(stderr));
  dup2(fileno(file), fileno(stderr));
  f();
  std::fflush(stderr);
  dup2(saved, fileno(stderr));
  close(saved);
  std::fclose(file);
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE("shot gives valid 352-float descriptors on the generated scene", "[shot]") {
  const Frame f = scene();
  const Keypoints k = every_nth(f, 7);
  const Descriptors d = shot()->describe(f, k);
  check_columns(d, 352, k.size());
  size_t valid = 0;
  for (bool v : d.valid) valid += v;
  // Every key point is on a densely sampled surface: at least 95% must be described.
  CHECK(static_cast<double>(valid) >= 0.95 * static_cast<double>(k.size()));
  // SHOT histograms are L2-normalised.
  for (long i = 0; i < d.size(); ++i)
    if (d.valid[static_cast<size_t>(i)]) REQUIRE(d.data.col(i).norm() == Approx(1.0).margin(1e-3));
}

TEST_CASE("shot matches a moved copy of the scene", "[shot]") {
  const auto [angle, t] = GENERATE(table<double, double>({{5.0, 0.5}, {40.0, 1.5}}));
  INFO("moved by " << angle << " deg about z and " << t << " m in x");
  const Frame src = scene();
  const Eigen::Isometry3d T = make_transform(angle, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(t, 0, 0));
  const Frame tgt = test::frame_of(transformed(*src.cloud, T), "moved");
  const Keypoints ks = every_nth(src, 7), kt = every_nth(tgt, 7);
  const auto d = shot();
  const Descriptors ds = d->describe(src, ks), dt = d->describe(tgt, kt);
  MatchOptions mo;
  mo.mutual = true;
  const auto c = match(ds, dt, mo);
  REQUIRE(c.size() > 50);
  const double rate = correspondence_success_rate(c, ks, kt, T, 0.02);
  INFO("mutual matches " << c.size() << ", success rate " << rate);
  // The brief's bar: more than half of the matches within tau = 2 cm of the truth.
  CHECK(rate > 0.5);
}

TEST_CASE("shot-colour gives 1344 floats and needs colour", "[shot]") {
  const Frame f = scene();
  const Keypoints k = every_nth(f, 11);
  const Descriptors d = shot({{"color", "true"}})->describe(f, k);
  check_columns(d, 1344, k.size());
  size_t valid = 0;
  for (bool v : d.valid) valid += v;
  CHECK(static_cast<double>(valid) >= 0.95 * static_cast<double>(k.size()));

  auto grey = std::make_shared<Cloud>(*f.cloud);
  for (auto& p : *grey) p.r = p.g = p.b = 0;
  try {
    shot({{"color", "true"}})->describe(test::frame_of(grey, "no_colour"), k);
    FAIL("expected an InputError");
  } catch (const InputError& e) {
    CHECK_THAT(std::string(e.what()) + " " + e.fix(), Catch::Contains("color: false"));
  }
  // auto: colour where the frame has it, plain SHOT (identical to color: false) where not
  check_columns(shot({{"color", "auto"}})->describe(f, k), 1344, k.size());
  const Frame g = test::frame_of(grey, "no_colour");
  const Descriptors plain = shot({{"color", "false"}})->describe(g, k);
  const Descriptors automatic = shot({{"color", "auto"}})->describe(g, k);
  check_columns(automatic, 352, k.size());
  CHECK(automatic.valid == plain.valid);
  CHECK((automatic.data - plain.data).cwiseAbs().maxCoeff() == 0.0f);
}

TEST_CASE("shot marks key points without a local reference frame invalid, in one log line", "[shot]") {
  const Frame f = scene();
  Keypoints k = every_nth(f, 50);
  // Key points far from the surface have no neighbours, hence no local frame.
  const size_t good = k.size();
  for (int i = 0; i < 20; ++i) {
    k.indices.push_back(0);
    k.positions.emplace_back(50.f + static_cast<float>(i), 50.f, 50.f);
    k.scores.push_back(0);
  }
  Descriptors d;
  // reglab's own log, captured at info level (spdlog's registry is shared with the plugin)
  std::ostringstream log;
  const auto previous = spdlog::default_logger();
  const auto level = spdlog::get_level();
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("capture", std::make_shared<spdlog::sinks::ostream_sink_mt>(log)));
  spdlog::set_level(spdlog::level::info);
  const std::string err = stderr_of([&] { d = shot()->describe(f, k); });
  spdlog::set_default_logger(previous);
  spdlog::set_level(level);
  check_columns(d, 352, k.size());
  for (size_t i = good; i < k.size(); ++i) CHECK_FALSE(d.valid[i]);
  // PCL prints one warning per such point; none of them may reach the console.
  CHECK_THAT(err, !Catch::Contains("local reference frame is not valid"));
  CHECK_THAT(err, !Catch::Contains("Neighborhood has less than 5"));
  // ... and reglab says it once: one line counting every invalid key point (the
  // 20 far ones at least)
  const std::string text = log.str();
  INFO("log:\n" << text);
  CHECK(std::count(text.begin(), text.end(), '\n') == 1);
  const auto at = text.find("shot: ");
  REQUIRE(at != std::string::npos);
  const int invalid = std::stoi(text.substr(at + 6));
  CHECK(invalid >= 20);
  CHECK(invalid <= static_cast<int>(k.size()));
  CHECK_THAT(text, Catch::Contains(" of " + std::to_string(k.size()) + " key points marked invalid"));
}

TEST_CASE("shot on degenerate input returns invalid columns, never NaN", "[shot]") {
  auto c = std::make_shared<Cloud>();
  for (int i = 0; i < 3; ++i) {
    Point p;
    p.x = 0.1f * static_cast<float>(i), p.y = 0, p.z = 1;
    p.normal_x = 0, p.normal_y = 0, p.normal_z = -1;
    c->push_back(p);
  }
  const Frame f = test::frame_of(c, "three_points");
  Keypoints k;
  for (int i = 0; i < 3; ++i) {
    k.indices.push_back(i);
    k.positions.push_back((*c)[static_cast<size_t>(i)].getVector3fMap());
    k.scores.push_back(0);
  }
  const Descriptors d = shot({{"radius", "0.5"}})->describe(f, k);
  check_columns(d, 352, 3);
  for (bool v : d.valid) CHECK_FALSE(v);
  CHECK(shot()->describe(f, Keypoints{}).size() == 0);
}

TEST_CASE("shot accepts a separate local reference frame radius", "[shot]") {
  const Frame f = scene();
  const Keypoints k = every_nth(f, 13);
  const Descriptors a = shot({{"radius", "6res"}, {"lrf_radius", "0"}})->describe(f, k);
  const Descriptors b = shot({{"radius", "6res"}, {"lrf_radius", "6res"}})->describe(f, k);
  const Descriptors c = shot({{"radius", "6res"}, {"lrf_radius", "9res"}})->describe(f, k);
  check_columns(c, 352, k.size());
  // 0 means "same as radius": identical descriptors.
  CHECK((a.data - b.data).cwiseAbs().maxCoeff() < 1e-6f);
  CHECK((a.data - c.data).cwiseAbs().maxCoeff() > 1e-3f);
}

// ---------------------------------------------------------------------------
// The plugin's own estimator against PCL's SHOTEstimationOMP and
// SHOTColorEstimationOMP (which compute their own LRFs with
// SHOTLocalReferenceFrameEstimationOMP) on real captures as paper-best's coarse
// stages see them. Stated tolerance: none, the values are PCL's bit for bit (the
// same neighbourhoods, nearest first, and PCL's arithmetic in PCL's order), and
// the validity flags are PCL's (a PCL column is valid when finite and non-zero).
#include <pcl/console/print.h>
#include <pcl/features/shot_lrf_omp.h>
#include <pcl/features/shot_omp.h>
#include <pcl/search/kdtree.h>

#include "reglab/support/support.hpp"

namespace {

template <class T>
std::shared_ptr<T> make(Kind kind, const std::string& name, const std::map<std::string, std::string>& values) {
  return test::registry().create<T>(name, test::registry().require(kind, name).info->params.with(values));
}

struct Coarse {
  Frame frame;
  Keypoints iss, grid;  // paper-best's ISS3D key points; uniform key points on a 3 cm grid
};

// A capture after paper-best's preprocessing and coarse copy: 1 cm voxel grid,
// normals at 3res, 2 cm voxel grid.
Coarse coarse(const std::string& file) {
  Frame f = test::frame_of(load_cloud(test::data_file(file)), file);
  f = make<Filter>(Kind::Filter, "voxel_grid", {{"leaf", "1cm"}})->apply(f);
  f = make<Filter>(Kind::Filter, "normals", {{"radius", "3res"}})->apply(f);
  f = make<Filter>(Kind::Filter, "voxel_grid", {{"leaf", "2cm"}})->apply(f);
  f.resolution = cloud_resolution(f.cloud);
  Coarse c;
  c.iss = make<Detector>(Kind::Detector, "iss3d", {{"salient_radius", "4res"}, {"non_max_radius", "2res"}})->detect(f);
  c.grid = make<Detector>(Kind::Detector, "uniform", {{"leaf", "3cm"}})->detect(f);
  c.frame = f;
  return c;
}

const Coarse& capture() {  // PCL's capture0001: no colour
  static const Coarse c = coarse("pcl-pairwise/capture0001.pcd");
  return c;
}
const Coarse& coloured() {  // the mOSD scene learn17: colour
  static const Coarse c = coarse("mosd/learn17.pcd");
  return c;
}

// PCL's estimator on the plugin's surface (the frame's points with normals) and
// key point cloud, with the LRFs of PCL's SHOTLocalReferenceFrameEstimationOMP at
// the LRF radius (what the plugin did before it had its own estimator; PCL's SHOT
// estimators compute the same frames themselves when the LRF radius is the
// support radius, but store a separate LRF radius as a float, so their own frames
// for 6 cm are those of 0.0599999987 m); PCL's per-point warnings silenced.
template <class Est, class Sig>
pcl::PointCloud<Sig> pcl_shot(const Frame& f, const Keypoints& kp, double radius, double lrf_radius, int threads) {
  const auto surface = support::surface_with_normals(f, "test");
  const auto input = support::keypoint_cloud(kp);
  const auto verbosity = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
  pcl::SHOTLocalReferenceFrameEstimationOMP<Point, pcl::ReferenceFrame> lrf;
  lrf.setNumberOfThreads(static_cast<unsigned>(threads));
  lrf.setInputCloud(input);
  lrf.setSearchSurface(surface);
  lrf.setRadiusSearch(lrf_radius > 0 ? lrf_radius : radius);
  auto frames = std::make_shared<pcl::PointCloud<pcl::ReferenceFrame>>();
  lrf.compute(*frames);
  Est est;
  est.setNumberOfThreads(static_cast<unsigned>(threads));
  est.setInputCloud(input);
  est.setSearchSurface(surface);
  est.setInputNormals(surface);
  est.setSearchMethod(std::make_shared<pcl::search::KdTree<Point>>());
  est.setRadiusSearch(radius);
  est.setInputReferenceFrames(frames);
  pcl::PointCloud<Sig> out;
  est.compute(out);
  pcl::console::setVerbosityLevel(verbosity);
  return out;
}

struct Comparison {
  size_t valid = 0, same_validity = 0, identical = 0;
  double max_abs = 0;
};

template <class Sig>
Comparison compare(const Descriptors& ours, const pcl::PointCloud<Sig>& ref, long dim) {
  Comparison c;
  REQUIRE(ours.dim() == dim);
  REQUIRE(static_cast<size_t>(ours.size()) == ref.size());
  for (size_t i = 0; i < ref.size(); ++i) {
    const Eigen::Map<const Eigen::VectorXf> h(ref[i].descriptor, dim);
    const bool pcl_valid = h.allFinite() && h.squaredNorm() > 0;
    c.same_validity += pcl_valid == ours.valid[i];
    if (!pcl_valid || !ours.valid[i]) continue;
    ++c.valid;
    const Eigen::VectorXf diff = ours.data.col(static_cast<long>(i)) - h;
    c.identical += diff.isZero(0);
    c.max_abs = std::max(c.max_abs, static_cast<double>(diff.cwiseAbs().maxCoeff()));
  }
  return c;
}

using PclShot = pcl::SHOTEstimationOMP<Point, Point, pcl::SHOT352, pcl::ReferenceFrame>;
using PclShotColour = pcl::SHOTColorEstimationOMP<Point, Point, pcl::SHOT1344, pcl::ReferenceFrame>;

}  // namespace

namespace {

// Ours against PCL's estimator `Est` at paper-best's 6res support: the same validity
// for every key point, over 200 valid, and every valid column bit-identical.
template <class Est, class Sig>
void check_equals_pcl(const Coarse& c, const Keypoints& k, long dim) {
  REQUIRE(k.size() > 200);
  const double radius = 6 * c.frame.resolution;
  const Descriptors ours =
      shot({{"radius", "6res"}, {"color", "auto"}, {"threads", "2"}})->describe(c.frame, k);
  const Comparison cmp = compare(ours, pcl_shot<Est, Sig>(c.frame, k, radius, 0, 2), dim);
  INFO(k.size() << " key points, " << cmp.valid << " valid, " << cmp.identical << " bit-identical, max |diff| "
                << cmp.max_abs);
  CHECK(cmp.same_validity == k.size());
  REQUIRE(cmp.valid > 200);
  CHECK(cmp.max_abs == 0);
  CHECK(cmp.identical == cmp.valid);
}

}  // namespace

TEST_CASE("shot: equals PCL's SHOTEstimationOMP on a real capture at paper-best's settings", "[shot]") {
  const Coarse& c = capture();
  const auto& kp = GENERATE(&Coarse::iss, &Coarse::grid);
  check_equals_pcl<PclShot, pcl::SHOT352>(c, c.*kp, 352);
}

TEST_CASE("shot: equals PCL's SHOTColorEstimationOMP on a real coloured capture", "[shot]") {
  const Coarse& c = coloured();
  REQUIRE(has_colour(*c.frame.cloud));
  const auto& kp = GENERATE(&Coarse::iss, &Coarse::grid);
  check_equals_pcl<PclShotColour, pcl::SHOT1344>(c, c.*kp, 1344);
}

TEST_CASE("shot: equals PCL with a separate LRF radius and with key points PCL cannot describe", "[shot]") {
  // A support below 3 grid spacings (many key points have fewer than 5 neighbours:
  // no LRF), an LRF radius larger than the support (valid LRFs over too few
  // descriptor neighbours) and smaller (the two searches differ), geometry and colour.
  const auto [radius, lrf] = GENERATE(table<double, double>({{0.035, 0.0}, {0.03, 0.06}, {0.09, 0.05}}));
  for (const bool colour : {false, true}) {
    const Coarse& c = colour ? coloured() : capture();
    const Keypoints& k = c.grid;
    INFO("radius " << radius << " m, lrf_radius " << lrf << " m, colour " << colour);
    const Descriptors ours = shot({{"radius", std::to_string(radius)},
                                   {"lrf_radius", std::to_string(lrf)},
                                   {"color", colour ? "true" : "false"},
                                   {"threads", "1"}})
                                 ->describe(c.frame, k);
    const Comparison cmp = colour ? compare(ours, pcl_shot<PclShotColour, pcl::SHOT1344>(c.frame, k, radius, lrf, 1), 1344)
                                  : compare(ours, pcl_shot<PclShot, pcl::SHOT352>(c.frame, k, radius, lrf, 1), 352);
    INFO(k.size() << " key points, " << cmp.valid << " valid, " << cmp.identical << " bit-identical, max |diff| "
                  << cmp.max_abs);
    CHECK(cmp.same_validity == k.size());
    CHECK(cmp.valid > 50);
    if (radius < 0.04 && !colour) CHECK(cmp.valid < k.size());  // the capture: some have fewer than 5 neighbours
    CHECK(cmp.max_abs == 0);
    CHECK(cmp.identical == cmp.valid);
    REQUIRE(ours.data.allFinite());
    for (long i = 0; i < ours.size(); ++i)
      if (!ours.valid[static_cast<size_t>(i)]) CHECK(ours.data.col(i).isZero(0));
  }
}

TEST_CASE("shot: 1 and 2 threads give bit-identical descriptors", "[shot]") {
  for (const bool colour : {false, true}) {
    const Coarse& c = colour ? coloured() : capture();
    INFO("colour " << colour);
    const std::map<std::string, std::string> p{{"radius", "6res"}, {"color", colour ? "true" : "false"}};
    auto with = [&](const char* threads) {
      auto q = p;
      q["threads"] = threads;
      return shot(q)->describe(c.frame, c.grid);
    };
    const Descriptors one = with("1"), two = with("2");
    CHECK(one.valid == two.valid);
    CHECK((one.data.array() == two.data.array()).all());
  }
}

// shot_math.hpp: the plugin's acos and atan2 against glibc's (PCL's), within 1
// ulp on 4 million arguments each (uniform, small, near +-1 and +-1/2 where the
// method changes, and on the axes), and exactly glibc's at the values PCL's
// branches depend on (acos(0) = pi/2 in double, atan2 of the axes).
#include <cstring>
#include <limits>
#include <random>

#include "shot_math.hpp"

namespace {
int64_t ulps_apart(double a, double b) {
  int64_t ia, ib;
  std::memcpy(&ia, &a, sizeof a);
  std::memcpy(&ib, &b, sizeof b);
  if (ia < 0) ia = std::numeric_limits<int64_t>::min() - ia;  // ordered as the doubles
  if (ib < 0) ib = std::numeric_limits<int64_t>::min() - ib;
  return ia > ib ? ia - ib : ib - ia;
}
}  // namespace

TEST_CASE("shot: its acos and atan2 are within 1 ulp of the library's", "[shot]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  int64_t worst_acos = 0, worst_atan2 = 0;
  long exact = 0;
  constexpr long kN = 4000000;
  for (long i = 0; i < kN; ++i) {
    double c = u(rng);
    switch (i % 5) {
      case 1: c = c * c * c * c * c * c * c; break;               // near 0
      case 2: c = std::copysign(1 - std::abs(c) * 1e-6, c); break;  // near +-1
      case 3: c = std::copysign(0.5 + c * 1e-3, c); break;          // either side of +-1/2
      default: break;
    }
    const double ours = shot_math::acos(c), lib = std::acos(c);
    worst_acos = std::max(worst_acos, ulps_apart(ours, lib));
    exact += ours == lib;
    // SHOT's azimuths: doubles of float coordinates, one of them 0 at times
    float fx = static_cast<float>(u(rng)), fy = static_cast<float>(u(rng));
    if (i % 7 == 0) fy *= 1e-6f;
    if (i % 11 == 0) fx = 0;
    if (i % 13 == 0) fy = 0;
    if (fx == 0 && fy == 0) continue;
    worst_atan2 = std::max(worst_atan2, ulps_apart(shot_math::atan2(fy, fx), std::atan2(double(fy), double(fx))));
  }
  INFO(exact << " of " << kN << " acos values exact");
  CHECK(worst_acos <= 1);
  CHECK(worst_atan2 <= 1);
  CHECK(exact > kN * 8 / 10);
  for (const double c : {0.0, 1.0, -1.0, 0.5, -0.5}) CHECK(shot_math::acos(c) == std::acos(c));
  for (const double x : {1.0, -1.0, 0.25})
    for (const double y : {1.0, -1.0, 0.0, 3.0}) CHECK(shot_math::atan2(y, x) == std::atan2(y, x));
  CHECK(shot_math::atan2(1.0, 0.0) == std::atan2(1.0, 0.0));
  CHECK(shot_math::atan2(-2.0, 0.0) == std::atan2(-2.0, 0.0));
}

// shot_math::sum_of_squares: the float of its square root is that of PCL's sum
// (one bin after the other), on sparse histograms with SHOT's kind of values
// (interpolation weights summed over neighbours: 0 to a few, shares down to
// 1e-9), and root_settled refuses a sum whose root lies at a float's rounding
// boundary, where the order of the additions could decide the float.
namespace {
template <int dim>
void check_sum_of_squares(std::mt19937_64& rng, long& settled_everywhere) {
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> h(dim);
  for (int trial = 0; trial < 20000; ++trial) {
    std::fill(h.begin(), h.end(), 0.0f);
    const int touched = 1 + static_cast<int>(rng() % (dim / 2));
    for (int t = 0; t < touched; ++t) {
      float v = 4 * u(rng);
      if (t % 3 == 0) v *= std::pow(10.0f, -9 * u(rng));
      h[rng() % dim] += v;
    }
    double chain = 0;
    for (int j = 0; j < dim; ++j) chain += h[j] * h[j];
    const double ours = shot_math::sum_of_squares<dim>(h.data());
    REQUIRE(static_cast<float>(std::sqrt(ours)) == static_cast<float>(std::sqrt(chain)));
    settled_everywhere += shot_math::root_settled(ours, dim);
  }
  std::fill(h.begin(), h.end(), 0.0f);
  CHECK(shot_math::sum_of_squares<dim>(h.data()) == 0);  // an empty histogram: PCL's 0 / 0
}
}  // namespace

TEST_CASE("shot: its sum of squares gives PCL's norm, and falls back at a rounding boundary", "[shot]") {
  std::mt19937_64 rng(11);
  long settled = 0;
  check_sum_of_squares<352>(rng, settled);
  check_sum_of_squares<1344>(rng, settled);
  CHECK(settled > 39900);  // the lanes' sum is used for nearly all
  // a sum whose square root is the midpoint of two floats (as a double): any
  // rounding of the sum can move its root's float either way
  const float f = 1.2345678f;
  const double mid = (static_cast<double>(f) + static_cast<double>(std::nextafter(f, 2.0f))) / 2;
  CHECK_FALSE(shot_math::root_settled(mid * mid, 1344));
  CHECK_FALSE(shot_math::root_settled(mid * mid, 8));
  CHECK(shot_math::root_settled(static_cast<double>(f) * f, 1344));  // a float's own square: far from a boundary
}

// shot's neighbour passes have a baseline copy (SSE2) and an AVX2 one (the same
// operations, no FMA): the same bits on a real capture with colour and without.
#include "reglab/cpu.hpp"

TEST_CASE("shot: its baseline and AVX2 copies give the same bits", "[shot]") {
  if (!cpu_has_avx2()) {
    WARN("this CPU has no AVX2: only the baseline copy runs");
    return;
  }
  for (const bool colour : {false, true}) {
    const Coarse& c = colour ? coloured() : capture();
    INFO("colour " << colour);
    const auto est = shot({{"radius", "6res"}, {"color", colour ? "true" : "false"}, {"threads", "1"}});
    detail::allow_wide_kernels(false);
    const Descriptors base = est->describe(c.frame, c.iss);
    detail::allow_wide_kernels(true);
    const Descriptors wide = est->describe(c.frame, c.iss);
    REQUIRE(base.valid == wide.valid);
    CHECK(std::count(base.valid.begin(), base.valid.end(), true) > 200);
    CHECK((base.data.array() == wide.data.array()).all());
  }
}
