// StudyCache's implementation: frames read once per worker, pairs transformed and
// preprocessed, key points, descriptors and features computed once per
// configuration and shared by the cells that need them.
#include "frames.hpp"

#include <cmath>
#include <random>

#include "reglab/cloud.hpp"
#include "reglab/input_output.hpp"
#include "reglab/threads.hpp"
#include "study_internal.hpp"

namespace reglab {

StudyCache::StudyCache() : impl_(std::make_unique<Impl>()) {}
StudyCache::~StudyCache() = default;

namespace {


// Two entries of one cache map, computed (concurrently when both are missing) and
// kept. Values are (result, seconds); the computations never touch the map.
template <class V, class FA, class FB>
std::pair<V, V> cached_pair(std::map<std::string, V>& map, const std::string& ka, const std::string& kb, FA fa,
                            FB fb) {
  const bool has_a = map.count(ka) > 0, has_b = map.count(kb) > 0;
  if (!has_a && !has_b && ka != kb) {
    auto r = run_both(fa, fb);
    map[ka] = r.first;
    map[kb] = r.second;
  } else {
    if (!has_a) map[ka] = fa();
    if (!map.count(kb)) map[kb] = fb();
  }
  return {map.at(ka), map.at(kb)};
}

const Frame& raw_frame(const DataEntry& d, size_t index, const Registry& registry, StudyCache& cache) {
  auto& raw = StudyCacheAccess::of(cache).raw[d.id];
  if (raw.size() <= index) {
    auto src = registry.create<Source>(d.source.plugin, d.source.params);
    // sources stream: read from the start up to `index`, keeping every frame read
    std::vector<Frame> frames;
    while (frames.size() <= index) {
      std::optional<Frame> f = src->next();
      if (!f)
        throw InputError("data '" + d.label + "' ended after " + std::to_string(frames.size()) + " frames, before frame " +
                             std::to_string(index),
                         "give the source more frames or lower max_pairs", d.where);
      frames.push_back(std::move(*f));
    }
    raw = std::move(frames);
  }
  return raw[index];
}

Eigen::Vector3d centroid(const Cloud& c) {
  Eigen::Vector3d s = Eigen::Vector3d::Zero();
  size_t n = 0;
  for (const auto& p : c.points)
    if (std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) {
      s += Eigen::Vector3d(p.x, p.y, p.z);
      ++n;
    }
  return n ? Eigen::Vector3d(s / static_cast<double>(n)) : Eigen::Vector3d::Zero();
}

// The transform as a similarity of the frame it moves: rotations and scaling are
// about the cloud's centroid (a rotation about the camera would also translate
// the scene by metres); translations go in a seeded random direction.
Eigen::Affine3d transform_matrix(const TransformSpec& t, const Cloud& cloud, unsigned long long seed) {
  Eigen::Affine3d A = Eigen::Affine3d::Identity();
  const Eigen::Vector3d c = centroid(cloud);
  switch (t.type) {
    case TransformSpec::Type::None:
      break;
    case TransformSpec::Type::Rotate:
      A = Eigen::Translation3d(c) * Eigen::AngleAxisd(t.degrees * M_PI / 180.0, t.axis) * Eigen::Translation3d(-c);
      break;
    case TransformSpec::Type::Translate: {
      std::mt19937_64 rng(seed);
      std::normal_distribution<double> n(0, 1);
      Eigen::Vector3d dir(n(rng), n(rng), n(rng));
      if (dir.norm() < 1e-12) dir = Eigen::Vector3d::UnitX();
      A = Eigen::Translation3d(dir.normalized() * t.distance_m);
      break;
    }
    case TransformSpec::Type::Scale:
      A = Eigen::Translation3d(c) * Eigen::Scaling(t.factor) * Eigen::Translation3d(-c);
      break;
  }
  return A;
}

}  // namespace

Cloud::Ptr moved_cloud(const Cloud& in, const Eigen::Affine3d& A) {
  Cloud::Ptr out(new Cloud(in));
  const Eigen::Matrix3d R = A.linear() / std::cbrt(A.linear().determinant());  // rotation part for normals
  for (auto& p : out->points) {
    const Eigen::Vector3d q = A * Eigen::Vector3d(p.x, p.y, p.z);
    p.x = static_cast<float>(q.x());
    p.y = static_cast<float>(q.y());
    p.z = static_cast<float>(q.z());
    const Eigen::Vector3d nn = R * Eigen::Vector3d(p.normal_x, p.normal_y, p.normal_z);
    p.normal_x = static_cast<float>(nn.x());
    p.normal_y = static_cast<float>(nn.y());
    p.normal_z = static_cast<float>(nn.z());
  }
  // the sensor moves with the scan: normals estimated on the copy are oriented
  // towards the moved viewpoint, as on a scan taken from there (with the
  // original's, most normals of mOSD learn17 moved 40 degrees and 1.5 m came
  // out flipped, and SHOT, which reads their signs, lost the copies:
  // tests/matrix/paper_pairs.py, issue 22)
  move_sensor(*out, A);
  return out;
}

double voxel_leaf(const PipelineSpec& p, const Registry& registry) { return Pipeline(p, registry).voxel_leaf(); }

std::string preprocess_key(const PipelineSpec& p) {
  std::string k;
  for (const auto& f : p.preprocess) {
    k += f.plugin + "{";
    for (const auto& [n, v] : f.params.values()) k += n + "=" + value_to_string(v) + ";";
    k += "}";
  }
  return hash_hex(k);
}

namespace {

std::string stage_key(const std::optional<StageSpec>& s) {
  if (!s) return "-";
  std::string k = s->plugin + "{";
  for (const auto& [n, v] : s->params.values())
    if (n != "threads") k += n + "=" + value_to_string(v) + ";";
  return k + "}";
}

// The worker's one object for this stage configuration (created on first use).
template <class T>
std::shared_ptr<T> plugin_object(const StageSpec& stage, const Registry& registry, StudyCache& cache) {
  std::string key = std::string(to_string(T::kind)) + ":" + stage.plugin + "{";
  for (const auto& [n, v] : stage.params.values()) key += n + "=" + value_to_string(v) + ";";
  auto& slot = StudyCacheAccess::of(cache).plugins[key + "}"];
  if (!slot) slot = registry.create<T>(stage.plugin, stage.params);
  return std::dynamic_pointer_cast<T>(slot);
}

// "Nres" lengths range-checked against the frame's resolution before the stage
// runs, as Pipeline does for its own stages: a swept radius of 900res would
// otherwise search for minutes.
void check_lengths(const StageSpec& stage, Kind kind, const Registry& registry, const Frame& f) {
  check_resolved_lengths(registry.require(kind, stage.plugin).info->params, stage.params, cloud_resolution(f),
                         stage.where, stage.plugin);
}

}  // namespace

PairFrames pair_frames(const StudySpec& spec, const Cell& cell, const PipelineSpec& pipeline_spec,
                       const Registry& registry, StudyCache& cache) {
  const DataEntry& d = spec.data[cell.data];
  const ExperimentSpec& e = spec.experiments[cell.experiment];
  const TransformSpec& t = e.transforms[cell.transform];
  const Frame& src_raw = raw_frame(d, cell.source_frame, registry, cache);
  const Frame& tgt_raw = raw_frame(d, cell.target_frame, registry, cache);
  const unsigned long long tseed = motion_seed(spec.seed, d, cell.target_frame, t, cell.repeat);
  if (!tgt_raw.cloud || !src_raw.cloud)
    throw InputError("data '" + d.label + "' gave a frame without a cloud", "check the source", d.where);
  const Eigen::Affine3d M = transform_matrix(t, *tgt_raw.cloud, tseed);
  PairFrames out;
  out.rigid = t.type != TransformSpec::Type::Scale;
  Eigen::Affine3d gt = Eigen::Affine3d::Identity();
  if (d.pairs == DataEntry::Pairs::Neighbours) {
    if (!src_raw.T_world_frame || !tgt_raw.T_world_frame)
      throw InputError("`pairs: neighbours` needs ground-truth poses, and data '" + d.label + "' has none",
                       "use a source with poses (kinect2 simulate, files with `poses`) or `pairs: moved_copy`", d.where);
    gt = Eigen::Affine3d((tgt_raw.T_world_frame->inverse() * *src_raw.T_world_frame).matrix());
  }
  out.A_target_source = M * gt;
  const Pipeline pre(pipeline_spec, registry);
  out.voxel_leaf = pre.voxel_leaf();
  const std::string pk = preprocess_key(pipeline_spec);
  out.exact_copy = d.pairs == DataEntry::Pairs::ExactCopy;
  out.source_key = d.id + "/" + std::to_string(cell.source_frame) + "/none/" + pk;
  out.target_key = d.id + "/" + std::to_string(cell.target_frame) + "/" + t.label + "/" + std::to_string(tseed) + "/" + pk +
                   (out.exact_copy ? "/exact" : "");
  const auto pre_side = [&pre](const Frame& f) {
    return timed([&] { return std::shared_ptr<const Frame>(std::make_shared<const Frame>(pre.preprocess(f))); });
  };
  auto& preprocessed = StudyCacheAccess::of(cache).preprocessed;
  Timed<Frame> sp, tp;
  if (out.exact_copy) {
    // the paper's protocol: the preprocessed source itself moved, point for point
    if (!preprocessed.count(out.source_key)) preprocessed[out.source_key] = pre_side(src_raw);
    sp = preprocessed.at(out.source_key);
    if (!preprocessed.count(out.target_key))
      preprocessed[out.target_key] = timed([&] {
        auto copy = std::make_shared<Frame>(*sp.first);
        copy->cloud = moved_cloud(*sp.first->cloud, M);
        return std::shared_ptr<const Frame>(copy);
      });
    tp = preprocessed.at(out.target_key);
  } else {
    std::tie(sp, tp) = cached_pair(
        preprocessed, out.source_key, out.target_key, [&] { return pre_side(src_raw); },
        [&] {
          // the copy is moved first and preprocessed after, so a voxel grid resamples it
          Frame moved = tgt_raw;
          moved.cloud = moved_cloud(*tgt_raw.cloud, M);
          return pre_side(moved);
        });
  }
  auto& views = StudyCacheAccess::of(cache).views;
  const auto view_of = [&](const Frame& raw, size_t frame) {
    const std::string key = d.id + "/" + std::to_string(frame);
    if (!views.count(key)) views[key] = shared_depth_view(raw);
    return views.at(key);
  };
  if (out.rigid) {  // a scaled copy has no camera that took it
    out.source_view = view_of(src_raw, cell.source_frame);
    const auto camera = out.exact_copy ? out.source_view : view_of(tgt_raw, cell.target_frame);
    if (camera) out.target_view = std::make_shared<const DepthView>(camera->moved(Eigen::Isometry3d(M.matrix())));
  }
  const auto& src = sp.first;
  const auto& tgt = tp.first;
  const double s_src = sp.second, s_tgt = tp.second;
  out.preprocess_s = std::max(s_src, s_tgt);
  // One value for the pair, as everywhere (DESIGN 4): here the untransformed source
  // frame's. The moved copy is the same scan resampled, so its measured value
  // differs only by resampling noise; taking the source's lets the source side's
  // key points and descriptors be computed once and reused by every transform of
  // that frame (a pair mean would differ per transform and defeat the cache).
  const double res = src->resolution;
  auto s = std::make_shared<Frame>(*src);
  auto g = std::make_shared<Frame>(*tgt);
  s->resolution = g->resolution = res;
  out.source = s;
  out.target = g;
  return out;
}

namespace {

std::string res_key(const Frame& f) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", f.resolution);
  return buf;
}

}  // namespace

TimedPair keypoints_pair(const PairFrames& pf, const StageSpec& detector, const Registry& registry, StudyCache& cache,
                         bool copy_keypoints) {
  const auto det = plugin_object<Detector>(detector, registry, cache);
  const auto side = [&](const Frame& f) {
    check_lengths(detector, Kind::Detector, registry, f);
    return timed([&] {
      try {
        return std::shared_ptr<const Keypoints>(std::make_shared<const Keypoints>(det->detect(f)));
      } catch (const InputError& e) {
        if (!e.where().file.empty()) throw;
        throw InputError(e.message(), e.fix(), detector.where);
      }
    });
  };
  const std::string d = "/" + stage_key(detector);
  auto& map = StudyCacheAccess::of(cache).keypoints;
  const std::string source_key = pf.source_key + "/" + res_key(*pf.source) + d;
  if (pf.exact_copy && copy_keypoints) {
    // the paper's protocol: key point i of the copy is the image of source key point i
    // (the kinds that copy them, matching and alignment, describe only copied ones)
    if (!map.count(source_key)) map[source_key] = side(*pf.source);
    const Timed<Keypoints> s = map.at(source_key);
    const std::string target_key = pf.target_key + "/" + res_key(*pf.target) + d + "/copied";
    if (!map.count(target_key))
      map[target_key] = timed([&] {
        auto k = std::make_shared<Keypoints>(*s.first);
        k->positions = moved_points(s.first->positions, pf.A_target_source);
        return std::shared_ptr<const Keypoints>(k);
      });
    return {s, map.at(target_key)};
  }
  return cached_pair(
      map, source_key, pf.target_key + "/" + res_key(*pf.target) + d, [&] { return side(*pf.source); },
      [&] { return side(*pf.target); });
}

// Descriptors of both sides' key points (cached on frame, resolution, detector and
// descriptor configuration): one descriptor object per configuration, and each
// side described once per worker, so the untransformed source side serves every
// transform of its frame.
std::pair<Timed<Descriptors>, Timed<Descriptors>> descriptors_pair(const PairFrames& pf, const TimedPair& kp,
                                                                   const StageSpec& detector,
                                                                   const StageSpec& descriptor,
                                                                   const Registry& registry, StudyCache& cache) {
  const auto desc = plugin_object<Descriptor>(descriptor, registry, cache);
  const std::string dk = "/" + stage_key(detector) + "/" + stage_key(descriptor);
  const auto side = [&](const Frame& f, const Keypoints& k) {
    check_lengths(descriptor, Kind::Descriptor, registry, f);
    return timed([&] {
      try {
        return std::shared_ptr<const Descriptors>(std::make_shared<const Descriptors>(desc->describe(f, k)));
      } catch (const InputError& e) {
        if (!e.where().file.empty()) throw;
        throw InputError(e.message(), e.fix(), descriptor.where);
      }
    });
  };
  return cached_pair(
      StudyCacheAccess::of(cache).descriptors, pf.source_key + "/" + res_key(*pf.source) + dk,
      pf.target_key + "/" + res_key(*pf.target) + dk, [&] { return side(*pf.source, *kp.first.first); },
      [&] { return side(*pf.target, *kp.second.first); });
}

// Detection and description of both sides through the pipeline (cached on frame,
// resolution, detector and descriptor configuration).
std::pair<std::shared_ptr<const PreparedFrame>, std::shared_ptr<const PreparedFrame>> features_pair(
    const PairFrames& pf, const Pipeline& pipeline, const Registry& registry, StudyCache& cache) {
  const PipelineSpec& spec = pipeline.spec();
  if (spec.aligner && spec.detector && spec.descriptor && spec.coarse_preprocess.empty()) {
    // the coarse stages see the preprocessed frame itself: the key points and
    // descriptors the repeatability and matching cells computed on the same frames
    // are the ones Pipeline::features would compute (same plugins, frame, resolution)
    const auto kp = keypoints_pair(pf, *spec.detector, registry, cache, true);
    const auto d = descriptors_pair(pf, kp, *spec.detector, *spec.descriptor, registry, cache);
    const auto make = [&](const std::shared_ptr<const Frame>& f, const auto& k, const auto& dd) {
      auto p = std::make_shared<PreparedFrame>();
      p->frame = *f;
      p->coarse = *f;
      p->keypoints = *k.first;
      p->descriptors = *dd.first;
      p->preprocess_s = pf.preprocess_s;
      p->detect_s = k.second;
      p->describe_s = dd.second;
      return p;
    };
    auto s = make(pf.source, kp.first, d.first), t = make(pf.target, kp.second, d.second);
    s->view = pf.source_view;
    t->view = pf.target_view;
    return {s, t};
  }
  const std::string d = "/" + stage_key(pipeline.spec().detector) + "/" + stage_key(pipeline.spec().descriptor);
  // the keys name the frame as moved (the target's transform and seed), so the
  // cached target carries the camera of that move
  const auto side = [&](const Frame& f, const std::shared_ptr<const DepthView>& view) {
    return timed([&] {
      auto p = std::make_shared<PreparedFrame>(pipeline.features(f, f.resolution));
      p->preprocess_s = pf.preprocess_s;
      p->view = view;
      return std::shared_ptr<const PreparedFrame>(p);
    });
  };
  const auto r = cached_pair(
      StudyCacheAccess::of(cache).features, pf.source_key + "/" + res_key(*pf.source) + d,
      pf.target_key + "/" + res_key(*pf.target) + d, [&] { return side(*pf.source, pf.source_view); },
      [&] { return side(*pf.target, pf.target_view); });
  return {r.first.first, r.second.first};
}

std::vector<Eigen::Vector3f> moved_points(const std::vector<Eigen::Vector3f>& pts, const Eigen::Affine3d& A) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.push_back((A * p.cast<double>()).cast<float>());
  return out;
}


}  // namespace reglab
