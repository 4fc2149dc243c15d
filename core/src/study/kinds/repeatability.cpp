// Experiment 1 (paper Fig. 2): detector repeatability |RK|/|K| over a distance
// threshold eps, source key points against the copy's (or the neighbour's,
// restricted to the overlap), both in source coordinates.
#include "../frames.hpp"
#include "../kind.hpp"
#include "../paper.hpp"
#include "../report_parts.hpp"
#include "reglab/metrics.hpp"
#include "reglab/yaml_util.hpp"

using nlohmann::json;

namespace reglab {
namespace {

struct RepeatabilityOptions : KindOptions {
  double max_eps = 0.03;  // `eps: {to: 3cm, steps: 30}`
  int eps_steps = 30;
};

class RepeatabilityKind : public StudyKind {
 public:
  std::string name() const override { return "repeatability"; }
  std::vector<std::string> option_keys() const override { return {"eps"}; }
  std::shared_ptr<const KindOptions> parse_options(const OptionLookup& get, const std::string& file) const override {
    auto o = std::make_shared<RepeatabilityOptions>();
    const YAML::Node eps = get("eps");
    if (!eps) return o;
    if (!eps.IsMap()) throw InputError("`eps` must be a map", "write `eps: {to: 3cm, steps: 30}`", yaml_location(file, eps));
    check_keys(eps, {"to", "steps"}, file, "eps");
    if (eps["to"]) {
      const Length l = parse_length(scalar(eps["to"], file, "to"), yaml_location(file, eps["to"]));
      if (l.in_resolution || l.value <= 0)
        throw InputError("`eps.to` must be a positive metric length", "write e.g. 3cm", yaml_location(file, eps["to"]));
      o->max_eps = l.value;
    }
    if (eps["steps"]) o->eps_steps = static_cast<int>(yaml_integer(eps["steps"], file, "steps", 1));
    return o;
  }
  bool runs(DataEntry::Pairs shape) const override { return shape != DataEntry::Pairs::Sequence; }
  bool uses_stage(const std::string& s) const override { return s == "detector"; }
  void validate(const ExperimentSpec& e, const StudySpec&, const std::string& file, const Registry&) const override {
    need_stages(e, file, {"detector"});
    if (e.sweep && e.sweep->stage != "detector")
      throw InputError("a repeatability experiment only runs the detector; the sweep is over " + e.sweep->path(),
                       "sweep a detector parameter, or remove the sweep (the curve is over eps)", e.sweep->where);
  }
  json config(const ExperimentSpec& e) const override {
    const auto& o = options_of<RepeatabilityOptions>(e);
    return {{"max_eps", o.max_eps}, {"eps_steps", o.eps_steps}};
  }
  double estimate_seconds(const StudySpec&, const Cell&) const override { return 0.6; }

  CellResult run(const CellInput& in) const override {
    const auto& o = options_of<RepeatabilityOptions>(in.experiment);
    CellResult r;
    const PairFrames pf = pair_frames(in.spec, in.cell, in.pipeline, in.registry, in.cache);
    const auto kp = keypoints_pair(pf, *in.pipeline.detector, in.registry, in.cache);
    const auto& ks = kp.first.first;
    const auto& kt = kp.second.first;
    const double ds = kp.first.second, dt = kp.second.second;
    // target key points (and the overlap cloud) back in source coordinates: one
    // formula for rigid and scaled copies; T_gt is then the identity
    const Eigen::Affine3d back = pf.A_target_source.inverse();
    const auto tk = moved_points(kt->positions, back);
    Cloud::Ptr overlap_cloud;
    OverlapRestriction overlap;
    if (in.spec.data[in.cell.data].pairs == DataEntry::Pairs::Neighbours) {
      overlap_cloud = moved_cloud(*pf.target->cloud, back);
      overlap.target = overlap_cloud.get();
      overlap.distance = pf.voxel_leaf > 0 ? pf.voxel_leaf : 2 * pf.source->resolution;
    }
    const auto curve =
        repeatability_curve(ks->positions, tk, Eigen::Isometry3d::Identity(), o.max_eps, o.eps_steps, overlap);
    const auto at = repeatability(ks->positions, tk, Eigen::Isometry3d::Identity(), o.max_eps, overlap);
    for (const auto& [eps, v] : curve) r.rows.push_back({"repeatability", eps, v});
    r.rows.push_back({"keypoints_source", std::nullopt, static_cast<double>(ks->size())});
    r.rows.push_back({"keypoints_target", std::nullopt, static_cast<double>(kt->size())});
    r.rows.push_back({"keypoints_considered", std::nullopt, static_cast<double>(at.considered)});
    r.timings_s = {{"preprocess", pf.preprocess_s}, {"detect", std::max(ds, dt)}};
    r.ok = true;
    return r;
  }

  std::string x_parameter(const Cell&) const override { return "eps"; }
  std::string figure_metric() const override { return "repeatability"; }
  std::string figure_ylabel() const override { return "repeatability |RK|/|K|"; }
  std::string figure_xlabel(const std::string&) const override { return "distance threshold eps (cm)"; }
  double figure_x_scale(const std::string&) const override { return 100.0; }
  bool curve_over_sweep() const override { return false; }
  void write_section(const std::vector<StoredCell>& cells, const std::string& name, std::ostream& md) const override {
    write_curve_counts(cells, name, "", {"keypoints_source", "keypoints_target", "keypoints_considered"},
                       StudyKind::figure_x_scale(sweep_parameter_of(cells, name)), md);
  }
  std::string protocol_note() const override {
    return "The exact copy holds the source's own points moved, so only the detector's response to the motion "
           "counts; the moved copy is resampled by the voxel grid after the move, so its key points shift by up to a "
           "leaf and some have no counterpart.";
  }

  std::vector<Finding> findings(const std::vector<StoredCell>& cells) const override {
    std::vector<Finding> out;
    const auto rep = aggregate_curves(cells, "repeatability");
    for (const std::string& ds : datasets_of(rep)) {
      const auto series = series_of_curves(rep, ds);
      // ranking by the mean repeatability over eps and all transforms
      std::string best, worst;
      double bv = -1, wv = 2;
      for (const auto& s : series) {
        const double m = mean_of(pool(rep, ds, s, any_transform));
        if (m > bv) bv = m, best = s;
        if (m < wv) wv = m, worst = s;
      }
      out.push_back(finding(ds, paper::kMostRepeatable.claim, paper::kMostRepeatable.paper,
                     best + " best (mean " + fmt(bv) + " over eps and transforms)",
                     verdict(series.count("iss3d") && series.size() > 1, best == "iss3d")));
      out.push_back(finding(ds, paper::kLeastRepeatable.claim, paper::kLeastRepeatable.paper,
                     worst + " worst (mean " + fmt(wv) + ")",
                     verdict(series.count("susan") && series.size() > 1, worst == "susan")));
      if (!series.count("iss3d")) continue;
      const double v = value_at(pool(rep, ds, "iss3d", is_rot5), paper::kIss3dEps);
      out.push_back(finding(ds, paper::kIss3dNearPerfect.claim, paper::kIss3dNearPerfect.paper,
                     "ISS3D " + fmt(v) + " at 0.5 cm", verdict(std::isfinite(v), v >= paper::kIss3dNearPerfect.level)));
      if (!series.count("sift3d")) continue;
      const Pooled q = pool(rep, ds, "sift3d", is_rot5);
      const double level = std::isfinite(v) ? v : paper::kIss3dNearPerfect.level;
      const double x = first_x_reaching(q, level);
      out.push_back(finding(ds, paper::kSift3dLargerEps.claim, paper::kSift3dLargerEps.paper,
                     std::isfinite(x) ? fmt(x * 100, 1) + " cm (level " + fmt(level, 2) + ")"
                                      : "never reaches " + fmt(level, 2) + " within the curve",
                     verdict(!q.y.empty(), !std::isfinite(x) || x > paper::kIss3dEps + 1e-9)));
    }
    return out;
  }
};

REGLAB_STUDY_KIND(10, RepeatabilityKind);

}  // namespace
}  // namespace reglab
