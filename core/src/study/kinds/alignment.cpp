// Experiment 3 (paper Fig. 5): the whole pipeline registers the pair (coarse
// alignment and refinement); the misalignment against the ground truth.
#include <algorithm>
#include <array>
#include <map>
#include <tuple>

#include "../frames.hpp"
#include "../kind.hpp"
#include "../paper.hpp"
#include "../report_parts.hpp"
#include "../study_internal.hpp"
#include "reglab/metrics.hpp"

using nlohmann::json;

namespace reglab {
namespace {

struct NoOptions : KindOptions {};

// One plain sentence per dataset and transform: which series wins, and by how
// much; at equal recall, mean RTEs under 0.1 mm apart are called a tie.
void write_winners(const std::vector<StoredCell>& cells, const std::string& experiment, std::ostream& md) {
  bool any = false;
  for (const Winner& w : alignment_winners(cells)) {
    if (w.experiment != experiment) continue;
    if (!any) md << "Which wins (the highest recall, then the lowest mean RTE):\n\n";
    any = true;
    md << "- " << w.dataset << ", " << w.transform << ", of " << w.series_compared << ": ";
    if (w.recall > w.runner_up_recall)
      md << "**" << w.series << "** (recall " << fmt(w.recall, 2) << ", mean RTE " << fmt_mm(w.rte_m)
         << "); the runner-up " << w.runner_up << " recovers fewer pairs (recall " << fmt(w.runner_up_recall, 2)
         << ")\n";
    else if (w.tie)
      md << "**" << w.series << "** and " << w.runner_up << " tie (recall " << fmt(w.recall, 2) << " each, mean RTE "
         << fmt_mm(w.rte_m) << " and " << fmt_mm(w.runner_up_rte_m) << ", under 0.1 mm apart)\n";
    else
      md << "**" << w.series << "** (recall " << fmt(w.recall, 2) << ", mean RTE " << fmt_mm(w.rte_m)
         << "); the runner-up " << w.runner_up << " recovers as many with a mean RTE of " << fmt_mm(w.runner_up_rte_m)
         << "\n";
  }
  if (any) md << "\n";
}

class AlignmentKind : public StudyKind {
 public:
  std::string name() const override { return "alignment"; }
  std::shared_ptr<const KindOptions> parse_options(const OptionLookup&, const std::string&) const override {
    return std::make_shared<NoOptions>();
  }
  bool runs(DataEntry::Pairs shape) const override { return shape != DataEntry::Pairs::Sequence; }
  bool uses_stage(const std::string&) const override { return true; }
  void validate(const ExperimentSpec& e, const StudySpec& study, const std::string&, const Registry&) const override {
    no_scale(e);
    // on an exact copy the copy's key points are the source's moved: the coarse
    // stages must see the preprocessed frame itself, not a coarse_preprocess'ed one
    for (size_t di : e.data)
      if (study.data[di].pairs == DataEntry::Pairs::ExactCopy)
        for (const auto& p : e.pipelines)
          if (!p.coarse_preprocess.empty())
            throw InputError("`pairs: exact_copy` takes the copy's key points from the source's, and pipeline '" +
                                 p.name + "' detects on a coarse_preprocess'ed frame",
                             "remove coarse_preprocess from the pipeline, or use `pairs: moved_copy`",
                             study.data[di].where);
  }
  json config(const ExperimentSpec&) const override { return json::object(); }
  double estimate_seconds(const StudySpec&, const Cell&) const override { return 2.0; }
  bool records_verdict() const override { return true; }

  CellResult run(const CellInput& in) const override {
    CellResult r;
    const PairFrames pf = pair_frames(in.spec, in.cell, in.pipeline, in.registry, in.cache);
    const Pipeline pipeline(in.pipeline, in.registry);
    const auto [s, t] = features_pair(pf, pipeline, in.registry, in.cache);
    const PairResult pr = pipeline.register_prepared(*s, *t);
    const Eigen::Isometry3d T_gt(pf.A_target_source.matrix());
    const Misalignment m = misalignment(*pf.source->cloud, pr.T_target_source, T_gt);
    const auto x = in.cell.x;
    r.rows.push_back({"rmse", x, m.rmse});
    r.rows.push_back({"mse", x, m.mse});
    r.rows.push_back({"rre_deg", x, rotation_error_deg(pr.T_target_source, T_gt)});
    r.rows.push_back({"rte_m", x, translation_error_m(pr.T_target_source, T_gt)});
    r.rows.push_back({"success", x, registration_success(pr.T_target_source, T_gt) ? 1.0 : 0.0});
    r.rows.push_back({"converged", x, pr.converged ? 1.0 : 0.0});  // verdict ok
    r.verdict = to_string(pr.verdict);
    r.rows.push_back({"fitness", x, pr.fitness});
    r.rows.push_back({"inlier_rmse", x, pr.inlier_rmse});
    if (pr.align) r.rows.push_back({"coarse_inliers", x, static_cast<double>(pr.align->inliers.size())});
    // the free-space evidence (PairResult::free_space_violation), when a camera's view was there
    if (pr.free_space_violation >= 0) r.rows.push_back({"free_space_violation", x, pr.free_space_violation});
    r.timings_s = pr.timings_s;
    r.ok = true;
    return r;
  }

  std::string figure_metric() const override { return "rmse"; }
  std::string figure_ylabel() const override { return "misalignment RMSE (cm)"; }
  std::string figure_xlabel(const std::string& p) const override { return p.empty() ? "cell" : p + " (cm)"; }
  double figure_y_scale() const override { return 100.0; }

  // secondary numbers: mean RRE/RTE/recall and the verdicts per series and transform
  void write_section(const std::vector<StoredCell>& cells, const std::string& name, std::ostream& md) const override {
    md << "| dataset | transform | pipeline | mean RMSE (cm) | mean RRE (deg) | mean RTE (cm) | recall "
          "| verdicts ok / weak / failed |\n"
          "|---|---|---|---|---|---|---|---|\n";
    using Key = std::tuple<std::string, std::string, std::string>;
    std::map<Key, std::array<double, 5>> acc;
    std::map<Key, VerdictCounts> verdicts;
    for (const auto& s : cells) {
      if (!s.result.ok || s.cell.experiment_name != name) continue;
      const Key k{s.cell.dataset, s.cell.transform_label, series_of(s.cell)};
      add_verdict(verdicts[k], s);
      auto& a = acc[k];
      for (const auto& r : s.result.rows) {
        if (r.metric == "rmse") a[0] += r.value;
        if (r.metric == "rre_deg") a[1] += r.value;
        if (r.metric == "rte_m") a[2] += r.value;
        if (r.metric == "success") a[3] += r.value;
      }
      a[4] += 1;
    }
    for (const auto& [k, a] : acc) {
      const VerdictCounts& v = verdicts[k];
      md << "| " << std::get<0>(k) << " | " << std::get<1>(k) << " | " << std::get<2>(k) << " | "
         << fmt(a[0] / a[4] * 100, 2) << " | " << fmt(a[1] / a[4], 2) << " | " << fmt(a[2] / a[4] * 100, 2) << " | "
         << fmt(a[3] / a[4], 2) << " | " << v.ok << " / " << v.weak << " / " << v.failed
         << (v.unrecorded ? " (" + std::to_string(v.unrecorded) + " unrecorded)" : std::string()) << " |\n";
    }
    md << "\n";
    write_winners(cells, name, md);
    write_curve_counts(cells, name, "rmse", {"coarse_inliers"}, figure_x_scale(sweep_parameter_of(cells, name)), md);
  }
  std::string protocol_note() const override {
    return "The exact copy gives the coarse alignment correspondences between identical points; on the resampled copy "
           "they are displaced by up to a voxel leaf and partly wrong, which the refinement must absorb.";
  }

  std::vector<Finding> findings(const std::vector<StoredCell>& cells) const override {
    std::vector<Finding> out;
    const auto rmse = aggregate_curves(cells, "rmse");
    for (const std::string& ds : datasets_of(rmse)) {
      const auto series = series_of_curves(rmse, ds);
      double best = std::nan("");
      std::string who;
      for (const auto& s : series) {
        const double m = min_of(pool(rmse, ds, s, is_rot5));
        if (std::isfinite(m) && !(m >= best)) best = m, who = s;
      }
      if (!who.empty())
        out.push_back(finding(ds, paper::kRotationMisalignment.claim, paper::kRotationMisalignment.paper,
                       fmt(best * 100, 2) + " cm (" + who + ", best radius)",
                       verdict(true, best < paper::kRotationMisalignment.level)));
      for (const auto& c : paper::kTranslationMisalignment)
        for (const auto& s : series) {
          if (s.rfind(c.prefix, 0) != 0) continue;
          const double m = min_of(pool(rmse, ds, s, is_translate));
          if (!std::isfinite(m)) continue;
          out.push_back(finding(ds, s + " misalignment under translation", c.paper,
                         fmt(m * 100, 2) + " cm (best radius)", verdict(true, m <= 2 * c.level)));
        }
    }
    return out;
  }
};

REGLAB_STUDY_KIND(30, AlignmentKind);

}  // namespace

std::vector<Winner> alignment_winners(const std::vector<StoredCell>& cells) {
  struct Sums {
    double success = 0, rte = 0;
    size_t n = 0;
  };
  using Group = std::tuple<std::string, std::string, std::string>;  // experiment, dataset, transform
  std::map<Group, std::map<std::string, Sums>> groups;
  for (const auto& s : cells) {
    if (!s.result.ok || s.cell.kind != "alignment") continue;
    Sums& a = groups[{s.cell.experiment_name, s.cell.dataset, s.cell.transform_label}][series_of(s.cell)];
    for (const auto& r : s.result.rows) {
      if (r.metric == "success") a.success += r.value;
      if (r.metric == "rte_m") a.rte += r.value;
    }
    ++a.n;
  }
  std::vector<Winner> out;
  for (const auto& [g, series] : groups) {
    if (series.size() < 2) continue;
    std::vector<std::pair<std::string, Sums>> ranked(series.begin(), series.end());
    // highest recall first, then the lower mean RTE, then the name (a stable order)
    std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) {
      const double ra = a.second.success / a.second.n, rb = b.second.success / b.second.n;
      if (ra != rb) return ra > rb;
      return a.second.rte / a.second.n < b.second.rte / b.second.n;
    });
    Winner w;
    std::tie(w.experiment, w.dataset, w.transform) = g;
    w.series = ranked[0].first;
    w.recall = ranked[0].second.success / ranked[0].second.n;
    w.rte_m = ranked[0].second.rte / ranked[0].second.n;
    w.runner_up = ranked[1].first;
    w.runner_up_recall = ranked[1].second.success / ranked[1].second.n;
    w.runner_up_rte_m = ranked[1].second.rte / ranked[1].second.n;
    w.series_compared = ranked.size();
    w.tie = w.recall == w.runner_up_recall && w.runner_up_rte_m - w.rte_m < 1e-4;
    out.push_back(w);
  }
  return out;
}

}  // namespace reglab
