// Experiment 2 (paper Fig. 4): the matching success rate of detector and
// descriptor, nearest neighbours in descriptor space (as PCL's
// CorrespondenceEstimation the paper used), over a descriptor parameter.
#include <algorithm>

#include "../frames.hpp"
#include "../kind.hpp"
#include "../paper.hpp"
#include "../report_parts.hpp"
#include "reglab/matching.hpp"
#include "reglab/metrics.hpp"
#include "reglab/yaml_util.hpp"

using nlohmann::json;

namespace reglab {
namespace {

struct MatchingOptions : KindOptions {
  double tau = 0;  // `tau: 2cm`: a match is correct within tau; 0 = 2 x voxel leaf
};

// The paper's definition on an exact copy ("p_i is actually p_j"): a match is
// correct when it pairs a key point with its own image (the same index).
SuccessRate own_image_success(const std::vector<Correspondence>& corr) {
  SuccessRate sr;
  sr.total = corr.size();
  for (const auto& c : corr) sr.correct += c.source == c.target;
  sr.rate = sr.total ? static_cast<double>(sr.correct) / static_cast<double>(sr.total) : 0.0;
  return sr;
}

class MatchingKind : public StudyKind {
 public:
  std::string name() const override { return "matching"; }
  std::vector<std::string> option_keys() const override { return {"tau"}; }
  std::shared_ptr<const KindOptions> parse_options(const OptionLookup& get, const std::string& file) const override {
    auto o = std::make_shared<MatchingOptions>();
    if (const YAML::Node tau = get("tau")) {
      const Length l = parse_length(scalar(tau, file, "tau"), yaml_location(file, tau));
      if (l.in_resolution || l.value <= 0)
        throw InputError("`tau` must be a positive metric length", "write e.g. 2cm", yaml_location(file, tau));
      o->tau = l.value;
    }
    return o;
  }
  bool runs(DataEntry::Pairs shape) const override { return shape != DataEntry::Pairs::Sequence; }
  bool uses_stage(const std::string& s) const override { return s == "detector" || s == "descriptor"; }
  void validate(const ExperimentSpec& e, const StudySpec& study, const std::string& file,
                const Registry& registry) const override {
    need_stages(e, file, {"detector", "descriptor"});
    no_scale(e);
    if (e.sweep && e.sweep->stage != "detector" && e.sweep->stage != "descriptor")
      throw InputError("a matching experiment runs detector and descriptor only; the sweep is over " + e.sweep->path(),
                       "sweep a detector or descriptor parameter", e.sweep->where);
    // tau is the moved copy's and the neighbours' tolerance; an exact copy needs none
    bool tolerance = false;
    for (size_t di : e.data) tolerance = tolerance || study.data[di].pairs != DataEntry::Pairs::ExactCopy;
    if (tolerance && options_of<MatchingOptions>(e).tau <= 0)
      for (const auto& p : e.pipelines)
        if (voxel_leaf(p, registry) <= 0)
          throw InputError("matching needs tau: pipeline '" + p.name + "' has no metric voxel_grid leaf to take 2 x leaf from",
                           "give `tau: 2cm`", e.where);
  }
  json config(const ExperimentSpec& e) const override { return {{"tau", options_of<MatchingOptions>(e).tau}}; }
  double estimate_seconds(const StudySpec&, const Cell&) const override { return 1.0; }

  CellResult run(const CellInput& in) const override {
    CellResult r;
    const PairFrames pf = pair_frames(in.spec, in.cell, in.pipeline, in.registry, in.cache);
    const auto kp = keypoints_pair(pf, *in.pipeline.detector, in.registry, in.cache, true);
    const auto& ks = kp.first.first;
    const auto& kt = kp.second.first;
    const double ds = kp.first.second, dt = kp.second.second;
    const auto described =
        descriptors_pair(pf, kp, *in.pipeline.detector, *in.pipeline.descriptor, in.registry, in.cache);
    const double describe_s = std::max(described.first.second, described.second.second);
    const auto t0 = Clock::now();
    const auto corr = match(*described.first.first, *described.second.first, MatchOptions{});
    const double match_s = seconds_since(t0);
    const double tau = options_of<MatchingOptions>(in.experiment).tau;
    const Eigen::Isometry3d T(pf.A_target_source.matrix());
    const SuccessRate sr = pf.exact_copy ? own_image_success(corr)
                                         : correspondence_success(corr, ks->positions, kt->positions, T,
                                                                  tau > 0 ? tau : 2 * pf.voxel_leaf);
    r.rows.push_back({"success_rate", in.cell.x, sr.rate});
    r.rows.push_back({"correct", in.cell.x, static_cast<double>(sr.correct)});
    r.rows.push_back({"correspondences", in.cell.x, static_cast<double>(sr.total)});
    r.rows.push_back({"keypoints_source", std::nullopt, static_cast<double>(ks->size())});
    r.rows.push_back({"keypoints_target", std::nullopt, static_cast<double>(kt->size())});
    r.timings_s = {{"preprocess", pf.preprocess_s}, {"detect", std::max(ds, dt)}, {"describe", describe_s},
                   {"match", match_s}};
    r.ok = true;
    return r;
  }

  std::string figure_metric() const override { return "success_rate"; }
  std::string figure_ylabel() const override { return "matching success rate"; }
  std::string figure_xlabel(const std::string& p) const override { return p.empty() ? "cell" : p + " (cm)"; }
  void write_section(const std::vector<StoredCell>& cells, const std::string& name, std::ostream& md) const override {
    write_curve_counts(cells, name, "success_rate",
                       {"keypoints_source", "keypoints_target", "correspondences", "correct"},
                       figure_x_scale(sweep_parameter_of(cells, name)), md);
  }
  std::string protocol_note() const override {
    return "On the exact copy the copy's key points are the source's moved and a rigid-invariant descriptor finds "
           "each point's own image; on the moved copy key points are detected again on the resampled cloud, so their "
           "neighbourhoods and descriptors differ and a match counts only within tau of the true position.";
  }

  std::vector<Finding> findings(const std::vector<StoredCell>& cells) const override {
    std::vector<Finding> out;
    const auto succ = aggregate_curves(cells, "success_rate");
    for (const std::string& ds : datasets_of(succ)) {
      const auto series = series_of_curves(succ, ds);
      for (const auto& c : paper::kTranslationSuccess) {
        if (!series.count(c.series)) continue;
        const Pooled p = pool(succ, ds, c.series, is_translate);
        if (p.y.empty()) continue;
        const size_t b = argmax(p);
        out.push_back(finding(ds, std::string(c.series) + " success rate under translation", c.paper,
                       fmt(p.y[b]) + " (best, at radius " + fmt(p.x[b] * 100, 1) + " cm)",
                       verdict(true, p.y[b] > c.level)));
      }
      // best radius over all combinations and transforms
      for (const auto& s : series) {
        const Pooled p = pool(succ, ds, s, any_transform);
        if (p.y.empty()) continue;
        const size_t b = argmax(p);
        // radii tied at the best value (an exact copy scores 1.0 at every radius) do not show an optimum
        const auto in_range = [](double x) { return x >= paper::kBestRadiusFrom - 1e-9 && x <= paper::kBestRadiusTo + 1e-9; };
        std::vector<double> tied;
        for (size_t i = 0; i < p.x.size(); ++i)
          if (p.y[i] >= p.y[b] - 1e-12) tied.push_back(p.x[i]);
        const bool holds = std::all_of(tied.begin(), tied.end(), in_range);
        out.push_back(finding(ds, "best descriptor radius for " + s, paper::kBestRadius,
                              tied.size() == 1 ? fmt(p.x[b] * 100, 1) + " cm"
                                               : fmt(tied.front() * 100, 1) + "-" + fmt(tied.back() * 100, 1) +
                                                     " cm, tied at " + fmt(p.y[b]),
                              verdict(true, holds)));
      }
    }
    return out;
  }
};

REGLAB_STUDY_KIND(20, MatchingKind);

}  // namespace
}  // namespace reglab
