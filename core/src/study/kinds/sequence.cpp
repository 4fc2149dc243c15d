// Experiment 4 (paper Fig. 6, DESIGN 6b): a 360-degree sequence registered view
// after view by the sequence module, against the ground-truth poses.
#include <algorithm>

#include "../frames.hpp"
#include "../kind.hpp"
#include "../paper.hpp"
#include "../report_parts.hpp"
#include "reglab/cloud.hpp"
#include "reglab/engine/sequence.hpp"
#include "reglab/yaml_util.hpp"

using nlohmann::json;

namespace reglab {
namespace {

const char* const kKind = "sequence";

// ---- the report

// Mean seconds per registered view (odometry and loop closure timings over the views).
double seconds_per_view(const std::vector<StoredCell>& cells, const std::string& experiment, const std::string& dataset,
                        const std::string& series) {
  double seconds = 0, views = 0;
  for (const auto& s : cells) {
    if (!s.result.ok || s.cell.experiment_name != experiment || s.cell.dataset != dataset || series_of(s.cell) != series)
      continue;
    for (const auto& [stage, t] : s.result.timings_s)
      if (stage == "odometry" || stage == "loop_closure") seconds += t;
    for (const auto& r : s.result.rows)
      if (r.metric == "views") views += r.value;
  }
  return views > 0 ? seconds / views : std::nan("");
}

// (experiment, dataset) -> series of the sequence cells, in cell order
std::vector<std::pair<std::pair<std::string, std::string>, std::vector<std::string>>> sequence_groups(
    const std::vector<StoredCell>& cells) {
  std::vector<std::pair<std::pair<std::string, std::string>, std::vector<std::string>>> out;
  for (const auto& s : cells) {
    if (s.cell.kind != kKind || !s.result.ok) continue;
    const auto key = std::make_pair(s.cell.experiment_name, s.cell.dataset);
    auto it = std::find_if(out.begin(), out.end(), [&](const auto& g) { return g.first == key; });
    if (it == out.end()) {
      out.push_back({key, {}});
      it = out.end() - 1;
    }
    const std::string series = series_of(s.cell);
    if (std::find(it->second.begin(), it->second.end(), series) == it->second.end()) it->second.push_back(series);
  }
  return out;
}

// One plain sentence per dataset, by odometry alone and with loop closure: which
// configuration wins and by how much (sequence_winners).
void write_sequence_winners(const std::vector<StoredCell>& cells, const std::string& experiment, std::ostream& md) {
  bool any = false;
  for (const bool loop : {false, true})
    for (const SequenceWinner& w : sequence_winners(cells, loop)) {
      if (w.experiment != experiment) continue;
      if (!any) md << "Which wins (the fewest failed views, then the lowest ATE RMSE):\n\n";
      any = true;
      md << "- " << w.dataset << ", " << (loop ? "with loop closure" : "odometry alone") << ", of "
         << w.series_compared << ": ";
      if (w.failures < w.runner_up_failures)
        md << "**" << w.series << "** (" << fmt(w.failures, 1) << " failed views, ATE " << fmt_mm(w.ate_m)
           << "); the runner-up " << w.runner_up << " fails more views (" << fmt(w.runner_up_failures, 1) << ")\n";
      else if (w.tie)
        md << "**" << w.series << "** and " << w.runner_up << " tie (ATE " << fmt_mm(w.ate_m) << " and "
           << fmt_mm(w.runner_up_ate_m) << ", under 0.1 mm apart)\n";
      else
        md << "**" << w.series << "** (ATE " << fmt_mm(w.ate_m) << "); the runner-up " << w.runner_up << " reaches "
           << fmt_mm(w.runner_up_ate_m) << "\n";
    }
  if (any) md << "\n";
}

// The series of a group that is configuration `c` ("" when the study has none).
std::string series_for(const std::vector<std::string>& series, const paper::SequenceConfig& c) {
  const std::string suffix = std::string(" ") + c.variant;
  for (const auto& s : series)
    if (s.find(c.refiner) != std::string::npos && s.size() > suffix.size() &&
        s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0)
      return s;
  return "";
}

std::vector<Finding> sequence_findings(const std::vector<StoredCell>& cells) {
  std::vector<Finding> out;
  for (const auto& [key, series] : sequence_groups(cells)) {
    const auto& [experiment, ds] = key;
    std::vector<std::pair<double, std::string>> ours;  // final error, label, in the paper's order
    for (const paper::SequenceConfig& c : paper::kSequence) {
      const std::string s = series_for(series, c);
      const double v = s.empty() ? std::nan("") : scalar_mean(cells, experiment, ds, s, "final_drift_m");
      const double m = s.empty() ? std::nan("") : scalar_mean(cells, experiment, ds, s, "max_cumulative_error_m");
      const double loop = s.empty() ? std::nan("") : scalar_mean(cells, experiment, ds, s, "final_drift_m_loop");
      std::string text = "not in this study";
      if (std::isfinite(v)) {
        // the paper's sequence has 36 views: a shorter one accumulates less error
        const double views = scalar_mean(cells, experiment, ds, s, "views");
        text = fmt(v * 100, 2) + " cm at the last of " + fmt(views, 0) + " views (largest " + fmt(m * 100, 2) + " cm)";
        if (std::isfinite(loop)) text += "; with loop closure " + fmt(loop * 100, 2) + " cm";
      }
      out.push_back(finding(ds, std::string("cumulative error of ") + c.label + ", no loop closure: at most the paper's",
                     c.paper, text, verdict(std::isfinite(v), v <= c.paper_m)));
      ours.emplace_back(v, c.label);
    }
    bool all = true, ordered = true;
    for (size_t i = 0; i < ours.size(); ++i) {
      all = all && std::isfinite(ours[i].first);
      if (i > 0 && all) ordered = ordered && ours[i - 1].first < ours[i].first;
    }
    std::string order;
    if (all) {
      auto sorted = ours;
      std::sort(sorted.begin(), sorted.end());
      for (const auto& [v, label] : sorted) order += (order.empty() ? "" : " < ") + label + " (" + fmt(v * 100, 2) + " cm)";
    } else {
      order = "the study does not run all four configurations";
    }
    out.push_back(finding(ds, "the paper's ordering: point-to-plane < point-to-point with coarse alignment < "
                                 "point-to-plane < point-to-point without",
                   paper::kSequenceOrder, order, verdict(all, ordered)));
    // beyond the paper: loop closure, and issue 9's goal of ten times better than 18 cm
    const std::string best = series_for(series, paper::kSequence[0]);
    if (!best.empty()) {
      const double ate = scalar_mean(cells, experiment, ds, best, "ate_rmse_m");
      const double ate_loop = scalar_mean(cells, experiment, ds, best, "ate_rmse_m_loop");
      const double drift_loop = scalar_mean(cells, experiment, ds, best, "final_drift_m_loop");
      if (std::isfinite(ate_loop))
        out.push_back(finding(ds, "with loop closure, point-to-plane with coarse alignment: ATE RMSE and final "
                                     "drift below 1.8 cm (ten times better than the paper's 18 cm)",
                       "18 cm (no loop closure)",
                       "ATE " + fmt(ate_loop * 100, 2) + " cm (odometry alone " + fmt(ate * 100, 2) + " cm), drift " +
                           fmt(drift_loop * 100, 2) + " cm",
                       verdict(true, ate_loop < paper::kLoopClosureGoal_m && drift_loop < paper::kLoopClosureGoal_m)));
    }
  }
  if (out.empty())
    out.push_back(Finding{"multi-view cumulative error (point-to-plane with init 18 cm, point-to-point 98 cm, no init 2.14 / "
                   "5.17 m)",
                   "18 cm / 98 cm / 2.14 m / 5.17 m", "the sequence kind is not part of this study", "not measured", "", "", ""});
  return out;
}


// ---- the kind

// Experiment 4 (DESIGN 6b): a 360-degree sequence registered view after view by the
// sequence module (run_sequence), against the ground-truth poses. The paper's 2 x 2
// is the matrix's refiners x this kind's `coarse: [true, false]`. Odometry does not
// depend on loop closure (the pose graph is solved after the last view), so one run
// with loop closure gives both: rows without a suffix are the odometry alone (loop
// closure off), rows ending in "_loop" are after the pose graph.

// A source over frames already read and preprocessed (the worker's cache), so the
// cells of one sequence read and preprocess every view once per worker.
class PreparedSequence : public Source {
 public:
  explicit PreparedSequence(std::vector<std::shared_ptr<const Frame>> frames) : frames_(std::move(frames)) {}
  std::optional<Frame> next() override {
    if (at_ >= frames_.size()) return std::nullopt;
    return *frames_[at_++];  // the cloud is shared read-only (Cloud::ConstPtr)
  }
  std::optional<size_t> size() const override { return frames_.size(); }

 private:
  std::vector<std::shared_ptr<const Frame>> frames_;
  size_t at_ = 0;
};

// The data entry's frames after the pipeline's preprocessing, cached under the keys
// the pair kinds use for an untransformed frame; the seconds are the sum of the
// preprocessing times (counted once, when computed).
std::pair<std::vector<std::shared_ptr<const Frame>>, double> sequence_frames(const DataEntry& d,
                                                                             const PipelineSpec& p,
                                                                             const Registry& registry,
                                                                             StudyCache& cache) {
  auto& map = StudyCacheAccess::of(cache).preprocessed;
  const std::string pk = preprocess_key(p);
  const auto key = [&](size_t i) { return d.id + "/" + std::to_string(i) + "/none/" + pk; };
  bool cached = true;
  for (size_t i = 0; i < d.frames && cached; ++i) cached = map.count(key(i)) > 0;
  if (!cached) {
    const Pipeline pre(p, registry);
    // sources stream: the raw frames are not kept, only their preprocessed clouds
    auto src = registry.create<Source>(d.source.plugin, d.source.params);
    for (size_t i = 0; i < d.frames; ++i) {
      std::optional<Frame> f = src->next();
      if (!f)
        throw InputError("data '" + d.label + "' ended after " + std::to_string(i) + " of " +
                             std::to_string(d.frames) + " frames",
                         "give the source more frames or lower max_pairs", d.where);
      if (!f->cloud || count_finite(*f->cloud) == 0)
        throw InputError("frame " + std::to_string(i) + " of data '" + d.label + "' has no points",
                         "remove the empty frame from the sequence or fix its source", d.where);
      if (!map.count(key(i)))
        map[key(i)] = timed([&] { return std::shared_ptr<const Frame>(std::make_shared<const Frame>(pre.preprocess(*f))); });
    }
  }
  std::vector<std::shared_ptr<const Frame>> frames;
  double seconds = 0;
  for (size_t i = 0; i < d.frames; ++i) {
    frames.push_back(map.at(key(i)).first);
    seconds += map.at(key(i)).second;
  }
  return {frames, seconds};
}

struct SequenceKindOptions : KindOptions {
  // with / without coarse alignment in the odometry (a dimension of the cross-product)
  std::vector<bool> coarse = {true};
  bool loop_closure = true;
  std::string odometry = "frame-to-frame";  // or frame-to-model
};

class SequenceKind : public StudyKind {
 public:
  std::string name() const override { return "sequence"; }
  std::vector<std::string> option_keys() const override { return {"coarse", "loop_closure", "odometry"}; }
  std::shared_ptr<const KindOptions> parse_options(const OptionLookup& get, const std::string& file) const override {
    auto o = std::make_shared<SequenceKindOptions>();
    if (const YAML::Node v = get("coarse")) {
      o->coarse.clear();
      if (v.IsSequence()) {
        for (const auto& b : v) o->coarse.push_back(yaml_boolean(b, file, "coarse"));
      } else {
        o->coarse.push_back(yaml_boolean(v, file, "coarse"));
      }
      if (o->coarse.empty())
        throw InputError("the `coarse` list is empty", "write `coarse: [true, false]`", yaml_location(file, v));
      if (o->coarse.size() == 2 && o->coarse[0] == o->coarse[1])
        throw InputError("`coarse` names one value twice", "write `coarse: [true, false]`", yaml_location(file, v));
      if (o->coarse.size() > 2)
        throw InputError("`coarse` has more than two values", "write `coarse: [true, false]`", yaml_location(file, v));
    }
    if (const YAML::Node v = get("loop_closure")) o->loop_closure = yaml_boolean(v, file, "loop_closure");
    if (const YAML::Node v = get("odometry")) {
      o->odometry = scalar(v, file, "odometry");
      if (o->odometry != "frame-to-frame" && o->odometry != "frame-to-model") {
        const std::string guess = did_you_mean(o->odometry, {"frame-to-frame", "frame-to-model"});
        throw InputError("unknown odometry '" + o->odometry + "'",
                         guess.empty() ? "use frame-to-frame or frame-to-model" : "did you mean '" + guess + "'?",
                         yaml_location(file, v));
      }
    }
    return o;
  }
  // a whole sequence is one cell
  bool runs(DataEntry::Pairs shape) const override { return shape == DataEntry::Pairs::Sequence; }
  // the coarse stages register the odometry (with coarse alignment) and the loop candidates
  bool uses_stage(const std::string&) const override { return true; }
  void validate(const ExperimentSpec& e, const StudySpec&, const std::string& file, const Registry&) const override {
    for (const auto& t : e.transforms)
      if (t.type != TransformSpec::Type::None)
        throw InputError("a sequence is registered as recorded: kind 'sequence' takes no transforms (" + t.label + ")",
                         "remove `transforms` from the sequence experiment", t.where);
    if (e.sweep)
      throw InputError("the sequence kind's curve is over the views; it takes no sweep",
                       "remove the sweep, or list the variants as pipelines in the matrix", e.sweep->where);
    need_stages(e, file, {"refiner"});
    const auto& coarse = options_of<SequenceKindOptions>(e).coarse;
    if (std::find(coarse.begin(), coarse.end(), true) != coarse.end())
      need_stages(e, file, {"detector", "descriptor", "aligner"});
  }
  json config(const ExperimentSpec& e) const override {
    const auto& o = options_of<SequenceKindOptions>(e);
    return {{"loop_closure", o.loop_closure}, {"odometry", o.odometry}};
  }
  std::vector<Variant> variants(const ExperimentSpec& e) const override {
    std::vector<Variant> v;
    for (const bool c : options_of<SequenceKindOptions>(e).coarse) v.push_back({c ? "coarse" : "no coarse", {{"coarse", c}}});
    return v;
  }
  double estimate_seconds(const StudySpec& spec, const Cell& cell) const override {
    return 0.5 * static_cast<double>(spec.data[cell.data].frames);  // per view, 2 cm voxel, 2 cores
  }
  CellResult run(const CellInput& in) const override {
    CellResult r;
    const DataEntry& d = in.spec.data[in.cell.data];
    const auto [frames, preprocess_s] = sequence_frames(d, in.pipeline, in.registry, in.cache);
    PipelineSpec ps = in.pipeline;
    ps.preprocess.clear();  // the frames come preprocessed; the sequence measures their resolution
    const Pipeline pipeline(ps, in.registry);
    const auto& o = options_of<SequenceKindOptions>(in.experiment);
    SequenceOptions so;
    so.coarse = o.coarse.at(in.cell.variant);
    so.loop_closure = o.loop_closure;
    so.odometry = o.odometry == "frame-to-model" ? OdometryMode::FrameToModel : OdometryMode::FrameToFrame;
    PreparedSequence source(frames);
    const SequenceResult sr = run_sequence(so, source, pipeline, in.registry);
    if (!sr.odometry_metrics || !sr.metrics)
      throw InputError("data '" + d.label + "' has no ground-truth poses, which the sequence kind measures against",
                       "use a source with poses (kinect2 simulate, files with `poses`)", d.where);
    const auto add = [&](const TrajectoryMetrics& m, const std::string& suffix) {
      for (size_t k = 0; k < m.cumulative_error_m.size(); ++k) {
        r.rows.push_back({"cumulative_error" + suffix, static_cast<double>(k), m.cumulative_error_m[k]});
        r.rows.push_back({"rotation_error_deg" + suffix, static_cast<double>(k), m.rotation_error_deg[k]});
      }
      double max_error = 0;
      for (double e : m.cumulative_error_m) max_error = std::max(max_error, e);
      r.rows.push_back({"max_cumulative_error_m" + suffix, std::nullopt, max_error});
      r.rows.push_back({"final_drift_m" + suffix, std::nullopt, m.final_drift_m});
      r.rows.push_back({"final_rotation_drift_deg" + suffix, std::nullopt, m.final_rotation_drift_deg});
      r.rows.push_back({"ate_rmse_m" + suffix, std::nullopt, m.ate_rmse_m});
      r.rows.push_back({"rpe_translation_rmse_m" + suffix, std::nullopt, m.rpe_translation_rmse_m});
      r.rows.push_back({"rpe_rotation_rmse_deg" + suffix, std::nullopt, m.rpe_rotation_rmse_deg});
    };
    add(*sr.odometry_metrics, "");
    if (so.loop_closure) add(*sr.metrics, "_loop");
    size_t loops = 0;
    for (const auto& e : sr.edges) loops += e.kind == EdgeKind::Loop && e.active;
    double views_s = 0, loop_s = 0;
    for (const auto& v : sr.views) {
      views_s += v.seconds;
      loop_s += v.loop_seconds;
    }
    r.rows.push_back({"views", std::nullopt, static_cast<double>(sr.views.size())});
    r.rows.push_back({"failures", std::nullopt, static_cast<double>(sr.failures)});
    r.rows.push_back({"keyframes", std::nullopt, static_cast<double>(sr.keyframes)});
    r.rows.push_back({"loop_edges", std::nullopt, static_cast<double>(loops)});
    // seconds are timings, never rows: rows are the numbers a re-run must reproduce
    r.timings_s = {{"preprocess", preprocess_s},
                   {"odometry", views_s - loop_s},
                   {"loop_closure", loop_s},
                   {"pose_graph_and_model", std::max(0.0, sr.seconds - views_s)}};
    r.ok = true;
    return r;
  }

  std::string figure_metric() const override { return "cumulative_error"; }
  std::string figure_ylabel() const override { return "cumulative error (cm)"; }
  std::string figure_xlabel(const std::string&) const override { return "view"; }
  double figure_y_scale() const override { return 100.0; }
  bool curve_over_sweep() const override { return false; }
  // one line per configuration, with and without loop closure
  std::vector<Curve> figure_curves(const std::vector<StoredCell>& cells) const override {
    auto curves = aggregate_curves(cells, "cumulative_error");
    for (Curve c : aggregate_curves(cells, "cumulative_error_loop")) {
      c.series += " + loop closure";
      curves.push_back(std::move(c));
    }
    return curves;
  }
  void write_section(const std::vector<StoredCell>& cells, const std::string& name, std::ostream& md) const override {
    md << "Rows without loop closure are the odometry alone; with loop closure, after the pose graph (one run "
          "gives both: the graph is solved after the last view). Errors are against the ground-truth poses, "
          "after aligning the first pose (DESIGN 6).\n\n"
          "| dataset | configuration | views | failed views | loop edges | final error (cm) | ATE (cm) | RPE (cm) "
          "| RPE (deg) | with loop closure: final (cm) | ATE (cm) | RPE (cm) | s per view |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& [key, series] : sequence_groups(cells)) {
      if (key.first != name) continue;
      for (const auto& s : series) {
        // not structured bindings in the capture: C++17 lambdas cannot capture those (clang)
        const std::string& experiment = name;
        const std::string& dataset = key.second;
        const auto v = [&](const std::string& m) { return scalar_mean(cells, experiment, dataset, s, m); };
        md << "| " << key.second << " | " << s << " | " << fmt(v("views"), 0) << " | " << fmt(v("failures"), 1)
           << " | " << fmt(v("loop_edges"), 1) << " | " << fmt(v("final_drift_m") * 100, 2) << " | "
           << fmt(v("ate_rmse_m") * 100, 2) << " | " << fmt(v("rpe_translation_rmse_m") * 100, 2) << " | "
           << fmt(v("rpe_rotation_rmse_deg"), 3) << " | " << fmt(v("final_drift_m_loop") * 100, 2) << " | "
           << fmt(v("ate_rmse_m_loop") * 100, 2) << " | " << fmt(v("rpe_translation_rmse_m_loop") * 100, 2)
           << " | " << fmt(seconds_per_view(cells, name, key.second, s), 2) << " |\n";
      }
    }
    md << "\n";
    write_sequence_winners(cells, name, md);
  }
  std::vector<Finding> findings(const std::vector<StoredCell>& cells) const override { return sequence_findings(cells); }
};

REGLAB_STUDY_KIND(40, SequenceKind);

}  // namespace

std::vector<SequenceWinner> sequence_winners(const std::vector<StoredCell>& cells, bool loop) {
  std::vector<SequenceWinner> out;
  for (const auto& [key, series] : sequence_groups(cells)) {
    const auto& [experiment, dataset] = key;
    struct Score {
      std::string series;
      double failures, ate;
    };
    std::vector<Score> ranked;
    for (const auto& s : series) {
      const double ate = scalar_mean(cells, experiment, dataset, s, loop ? "ate_rmse_m_loop" : "ate_rmse_m");
      if (std::isfinite(ate)) ranked.push_back({s, scalar_mean(cells, experiment, dataset, s, "failures"), ate});
    }
    if (ranked.size() < 2) continue;
    // fewest failed views first, then the lower ATE, then cell order (stable)
    std::stable_sort(ranked.begin(), ranked.end(), [](const Score& a, const Score& b) {
      if (a.failures != b.failures) return a.failures < b.failures;
      return a.ate < b.ate;
    });
    SequenceWinner w;
    w.experiment = experiment;
    w.dataset = dataset;
    w.series = ranked[0].series;
    w.failures = ranked[0].failures;
    w.ate_m = ranked[0].ate;
    w.runner_up = ranked[1].series;
    w.runner_up_failures = ranked[1].failures;
    w.runner_up_ate_m = ranked[1].ate;
    w.series_compared = ranked.size();
    w.tie = w.failures == w.runner_up_failures && w.runner_up_ate_m - w.ate_m < 1e-4;
    out.push_back(w);
  }
  std::stable_sort(out.begin(), out.end(), [](const SequenceWinner& a, const SequenceWinner& b) {
    return std::tie(a.experiment, a.dataset) < std::tie(b.experiment, b.dataset);
  });
  return out;
}
}  // namespace reglab
