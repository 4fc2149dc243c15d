// What a study shows: results.csv (tidy rows), curves (means over data pairs),
// gnuplot figures, and report.md with the paper's reference numbers beside ours.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "study_internal.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace reglab {

std::string series_of(const Cell& c) {
  std::string s;
  for (const std::string* p : {&c.detector, &c.descriptor, &c.refiner})
    if (!p->empty()) s += (s.empty() ? "" : "-") + *p;
  if (s.empty()) s = c.aligner;
  if (!c.variant_label.empty()) s += (s.empty() ? "" : " ") + c.variant_label;
  return s;
}

namespace {

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string num(double v) {
  if (!std::isfinite(v)) return "";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string fmt(double v, int digits = 3) {
  if (!std::isfinite(v)) return "n/a";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

std::vector<TidyRow> tidy_rows(const std::vector<StoredCell>& cells, const std::string& study) {
  std::vector<TidyRow> out;
  for (const auto& s : cells) {
    if (!s.result.ok) continue;  // failed cells are listed in manifest.json with their reason
    const Cell& c = s.cell;
    for (const auto& r : s.result.rows) {
      TidyRow t;
      t.study = study;
      t.cell = c.id;
      t.dataset = c.dataset;
      t.frame = c.frame;
      t.transform = c.transform_label;
      t.detector = c.detector;
      t.descriptor = c.descriptor;
      t.aligner = c.aligner;
      t.refiner = c.refiner;
      t.parameter = r.x && c.kind == "repeatability" ? "eps" : r.x ? c.parameter : "";
      t.x = r.x;
      t.metric = r.metric;
      t.value = r.value;
      t.seconds = s.result.seconds;
      t.experiment = c.experiment_name;
      t.kind = c.kind;
      t.repeat = c.repeat;
      t.verdict = s.result.verdict;
      out.push_back(std::move(t));
    }
  }
  return out;
}

void write_csv(const std::vector<StoredCell>& cells, const std::string& study, const std::string& file) {
  std::ofstream out(file);
  out << "study,cell,dataset,frame,transform,detector,descriptor,aligner,refiner,parameter,x,metric,value,seconds,"
         "experiment,kind,repeat,verdict\n";
  for (const TidyRow& t : tidy_rows(cells, study))
    out << csv_field(t.study) << ',' << t.cell << ',' << csv_field(t.dataset) << ',' << csv_field(t.frame) << ','
        << csv_field(t.transform) << ',' << t.detector << ',' << t.descriptor << ',' << t.aligner << ',' << t.refiner
        << ',' << t.parameter << ',' << (t.x ? num(*t.x) : "") << ',' << t.metric << ',' << num(t.value) << ','
        << num(t.seconds) << ',' << csv_field(t.experiment) << ',' << t.kind << ',' << t.repeat << ',' << t.verdict
        << '\n';
}

std::vector<Curve> aggregate_curves(const std::vector<StoredCell>& cells, const std::string& metric) {
  // (experiment, dataset, transform, series) -> x -> (sum, n); std::map keeps the order stable
  std::map<std::tuple<std::string, std::string, std::string, std::string>, std::map<double, std::pair<double, size_t>>>
      acc;
  std::map<std::tuple<std::string, std::string, std::string, std::string>, std::string> kinds;
  for (const auto& s : cells) {
    if (!s.result.ok) continue;
    const Cell& c = s.cell;
    const auto key = std::make_tuple(c.experiment_name, c.dataset, c.transform_label, series_of(c));
    for (const auto& r : s.result.rows) {
      if (r.metric != metric || !r.x || !std::isfinite(r.value)) continue;
      auto& a = acc[key][*r.x];
      a.first += r.value;
      a.second += 1;
      kinds[key] = c.kind;
    }
  }
  std::vector<Curve> out;
  for (const auto& [key, xs] : acc) {
    Curve c;
    std::tie(c.experiment, c.dataset, c.transform, c.series) = key;
    c.kind = kinds[key];
    c.metric = metric;
    for (const auto& [x, a] : xs) {
      c.x.push_back(x);
      c.mean.push_back(a.first / static_cast<double>(a.second));
      c.n.push_back(a.second);
    }
    out.push_back(std::move(c));
  }
  return out;
}

namespace {

// Mean of a curve's y over transforms matching `pred`, per x, for one series of one dataset.
struct Pooled {
  std::vector<double> x, y;
};
Pooled pool(const std::vector<Curve>& curves, const std::string& dataset, const std::string& series,
            const std::function<bool(const std::string&)>& transform_pred) {
  std::map<double, std::pair<double, size_t>> acc;
  for (const Curve& c : curves) {
    if (c.dataset != dataset || c.series != series || !transform_pred(c.transform)) continue;
    for (size_t i = 0; i < c.x.size(); ++i) {
      acc[c.x[i]].first += c.mean[i] * static_cast<double>(c.n[i]);
      acc[c.x[i]].second += c.n[i];
    }
  }
  Pooled p;
  for (const auto& [x, a] : acc) {
    p.x.push_back(x);
    p.y.push_back(a.first / static_cast<double>(a.second));
  }
  return p;
}

double value_at(const Pooled& p, double x) {
  for (size_t i = 0; i < p.x.size(); ++i)
    if (std::abs(p.x[i] - x) < 1e-9) return p.y[i];
  return std::nan("");
}
double first_x_reaching(const Pooled& p, double level) {
  for (size_t i = 0; i < p.x.size(); ++i)
    if (p.y[i] >= level) return p.x[i];
  return std::nan("");
}
double mean_of(const Pooled& p) {
  if (p.y.empty()) return std::nan("");
  double s = 0;
  for (double v : p.y) s += v;
  return s / static_cast<double>(p.y.size());
}
size_t argmax(const Pooled& p) {
  size_t b = 0;
  for (size_t i = 1; i < p.y.size(); ++i)
    if (p.y[i] > p.y[b]) b = i;
  return b;
}
double min_of(const Pooled& p) {
  double m = std::nan("");
  for (double v : p.y)
    if (!(v >= m)) m = std::isnan(m) ? v : std::min(m, v);
  return m;
}

bool is_rot5(const std::string& t) { return t.rfind("rotate", 0) == 0 && t.find(" 5deg") != std::string::npos; }
bool is_translate(const std::string& t) { return t.rfind("translate", 0) == 0; }

std::set<std::string> datasets_of(const std::vector<Curve>& curves) {
  std::set<std::string> d;
  for (const auto& c : curves) d.insert(c.dataset);
  return d;
}
std::set<std::string> series_of_curves(const std::vector<Curve>& curves, const std::string& dataset) {
  std::set<std::string> s;
  for (const auto& c : curves)
    if (c.dataset == dataset) s.insert(c.series);
  return s;
}

std::string verdict(bool measured, bool holds) { return !measured ? "not measured" : holds ? "holds" : "does not hold"; }

// ---- the sequence kind ---------------------------------------------------------

// Mean of a scalar row (no x) over the ok cells of one dataset and series.
double scalar_mean(const std::vector<StoredCell>& cells, const std::string& experiment, const std::string& dataset,
                   const std::string& series, const std::string& metric) {
  double sum = 0;
  size_t n = 0;
  for (const auto& s : cells) {
    if (!s.result.ok || s.cell.experiment_name != experiment || s.cell.dataset != dataset || series_of(s.cell) != series)
      continue;
    for (const auto& r : s.result.rows)
      if (r.metric == metric && !r.x && std::isfinite(r.value)) {
        sum += r.value;
        ++n;
      }
  }
  return n ? sum / static_cast<double>(n) : std::nan("");
}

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
    if (s.cell.kind != "sequence" || !s.result.ok) continue;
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

// The paper's four configurations of experiment 4 and its numbers (metres).
struct PaperConfig {
  const char* refiner;  // a substring of the series
  const char* variant;
  const char* label;
  double paper_m;
  const char* paper;  // as the paper prints it
};
const PaperConfig kPaperSequence[] = {
    {"icp_point_to_plane", "coarse", "point-to-plane with coarse alignment", 0.18, "18 cm"},
    {"icp_point_to_point", "coarse", "point-to-point with coarse alignment", 0.98, "98 cm"},
    {"icp_point_to_plane", "no coarse", "point-to-plane without coarse alignment", 2.14, "2.14 m"},
    {"icp_point_to_point", "no coarse", "point-to-point without coarse alignment", 5.17, "5.17 m"}};

// The series of a group that is configuration `c` ("" when the study has none).
std::string series_for(const std::vector<std::string>& series, const PaperConfig& c) {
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
    for (const PaperConfig& c : kPaperSequence) {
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
      out.push_back({"[" + ds + "] cumulative error of " + c.label + ", no loop closure: at most the paper's",
                     c.paper, text, verdict(std::isfinite(v), v <= c.paper_m)});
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
    out.push_back({"[" + ds + "] the paper's ordering: point-to-plane < point-to-point with coarse alignment < "
                                 "point-to-plane < point-to-point without",
                   "18 cm < 98 cm < 2.14 m < 5.17 m", order, verdict(all, ordered)});
    // beyond the paper: loop closure, and issue 9's goal of ten times better than 18 cm
    const std::string best = series_for(series, kPaperSequence[0]);
    if (!best.empty()) {
      const double ate = scalar_mean(cells, experiment, ds, best, "ate_rmse_m");
      const double ate_loop = scalar_mean(cells, experiment, ds, best, "ate_rmse_m_loop");
      const double drift_loop = scalar_mean(cells, experiment, ds, best, "final_drift_m_loop");
      if (std::isfinite(ate_loop))
        out.push_back({"[" + ds + "] with loop closure, point-to-plane with coarse alignment: ATE RMSE and final "
                                     "drift below 1.8 cm (ten times better than the paper's 18 cm)",
                       "18 cm (no loop closure)",
                       "ATE " + fmt(ate_loop * 100, 2) + " cm (odometry alone " + fmt(ate * 100, 2) + " cm), drift " +
                           fmt(drift_loop * 100, 2) + " cm",
                       verdict(true, ate_loop < 0.018 && drift_loop < 0.018)});
    }
  }
  if (out.empty())
    out.push_back({"multi-view cumulative error (point-to-plane with init 18 cm, point-to-point 98 cm, no init 2.14 / "
                   "5.17 m)",
                   "18 cm / 98 cm / 2.14 m / 5.17 m", "the sequence kind is not part of this study", "not measured"});
  return out;
}

}  // namespace

std::vector<Finding> reference_findings(const std::vector<StoredCell>& cells) {
  std::vector<Finding> out;
  const auto rep = aggregate_curves(cells, "repeatability");
  const auto succ = aggregate_curves(cells, "success_rate");
  const auto rmse = aggregate_curves(cells, "rmse");
  auto all = [](const std::string&) { return true; };

  for (const std::string& ds : datasets_of(rep)) {
    const auto series = series_of_curves(rep, ds);
    // ranking by the mean repeatability over eps and all transforms
    std::string best, worst;
    double bv = -1, wv = 2;
    for (const auto& s : series) {
      const double m = mean_of(pool(rep, ds, s, all));
      if (m > bv) bv = m, best = s;
      if (m < wv) wv = m, worst = s;
    }
    out.push_back({"[" + ds + "] ISS3D is the most repeatable detector", "ISS3D best",
                   best + " best (mean " + fmt(bv) + " over eps and transforms)",
                   verdict(series.count("iss3d") && series.size() > 1, best == "iss3d")});
    out.push_back({"[" + ds + "] SUSAN is the least repeatable detector", "SUSAN worst",
                   worst + " worst (mean " + fmt(wv) + ")",
                   verdict(series.count("susan") && series.size() > 1, worst == "susan")});
    if (series.count("iss3d")) {
      const Pooled p = pool(rep, ds, "iss3d", is_rot5);
      const double v = value_at(p, 0.005);
      out.push_back({"[" + ds + "] ISS3D near-perfect at eps = 0.5 cm under 5 deg rotations",
                     "near 1.0 at 0.5 cm", "ISS3D " + fmt(v) + " at 0.5 cm",
                     verdict(std::isfinite(v), v >= 0.9)});
      if (series.count("sift3d")) {
        const Pooled q = pool(rep, ds, "sift3d", is_rot5);
        const double level = std::isfinite(v) ? v : 0.9;
        const double x = first_x_reaching(q, level);
        out.push_back({"[" + ds + "] SIFT3D needs a larger eps (1.3 cm) to reach ISS3D's level at 0.5 cm",
                       "1.3 cm", std::isfinite(x) ? fmt(x * 100, 1) + " cm (level " + fmt(level, 2) + ")"
                                                  : "never reaches " + fmt(level, 2) + " within the curve",
                       verdict(!q.y.empty(), !std::isfinite(x) || x > 0.005 + 1e-9)});
      }
    }
  }
  for (const std::string& ds : datasets_of(succ)) {
    const auto series = series_of_curves(succ, ds);
    for (const auto& [combo, level] : std::vector<std::pair<std::string, double>>{{"iss3d-shot", 0.99}, {"iss3d-fpfh", 0.9}}) {
      if (!series.count(combo)) continue;
      const Pooled p = pool(succ, ds, combo, is_translate);
      if (p.y.empty()) continue;
      const size_t b = argmax(p);
      out.push_back({"[" + ds + "] " + combo + " success rate under translation", "> " + fmt(level, 2),
                     fmt(p.y[b]) + " (best, at radius " + fmt(p.x[b] * 100, 1) + " cm)", verdict(true, p.y[b] > level)});
    }
    // best radius over all combinations and transforms
    for (const auto& s : series) {
      const Pooled p = pool(succ, ds, s, all);
      if (p.y.empty()) continue;
      const size_t b = argmax(p);
      out.push_back({"[" + ds + "] best descriptor radius for " + s, "3.5-4.5 cm", fmt(p.x[b] * 100, 1) + " cm",
                     verdict(true, p.x[b] >= 0.035 - 1e-9 && p.x[b] <= 0.045 + 1e-9)});
    }
  }
  for (const std::string& ds : datasets_of(rmse)) {
    const auto series = series_of_curves(rmse, ds);
    double best = std::nan("");
    std::string who;
    for (const auto& s : series) {
      const double m = min_of(pool(rmse, ds, s, is_rot5));
      if (std::isfinite(m) && !(m >= best)) best = m, who = s;
    }
    if (!who.empty())
      out.push_back({"[" + ds + "] misalignment under 5 deg rotations", "< 1 cm",
                     fmt(best * 100, 2) + " cm (" + who + ", best radius)", verdict(true, best < 0.01)});
    for (const auto& [prefix, paper] :
         std::vector<std::pair<std::string, std::string>>{{"sift3d-fpfh", "about 2 cm"}, {"sift3d-shot", "about 10 cm"}}) {
      for (const auto& s : series) {
        if (s.rfind(prefix, 0) != 0) continue;
        const double m = min_of(pool(rmse, ds, s, is_translate));
        if (!std::isfinite(m)) continue;
        const double target = prefix == "sift3d-fpfh" ? 0.02 : 0.10;
        out.push_back({"[" + ds + "] " + s + " misalignment under translation", paper,
                       fmt(m * 100, 2) + " cm (best radius)", verdict(true, m <= 2 * target)});
      }
    }
  }
  for (Finding& f : sequence_findings(cells)) out.push_back(std::move(f));
  return out;
}

// ---- figures ---------------------------------------------------------------

namespace {

std::string slug(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? c : '-';
  return o;
}

// gnuplot single-quoted strings have no escapes but '' (the terminals are set
// noenhanced, so an underscore in a plugin name is not a subscript)
std::string gp_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("''") : std::string(1, c);
  return o + "'";
}
std::string sh_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

bool have_gnuplot() { return std::system("command -v gnuplot >/dev/null 2>&1") == 0; }

// One figure: a panel per transform, a line per series. Returns the base name written.
std::string curve_figure(const std::vector<Curve>& curves, const std::string& experiment, const std::string& dataset,
                         const std::string& ylabel, const std::string& xlabel, double x_scale, double y_scale,
                         const fs::path& figdir) {
  std::vector<const Curve*> mine;
  std::vector<std::string> transforms;
  for (const Curve& c : curves)
    if (c.experiment == experiment && c.dataset == dataset) {
      mine.push_back(&c);
      if (std::find(transforms.begin(), transforms.end(), c.transform) == transforms.end())
        transforms.push_back(c.transform);
    }
  if (mine.empty()) return "";
  const std::string base = slug(experiment + "-" + dataset);
  const fs::path dat = figdir / (base + ".dat");
  {
    std::ofstream d(dat);
    for (const Curve* c : mine) {
      d << "# " << c->transform << " | " << c->series << "\n";
      for (size_t i = 0; i < c->x.size(); ++i) d << c->x[i] * x_scale << " " << c->mean[i] * y_scale << "\n";
      d << "\n\n";
    }
  }
  const int panels = static_cast<int>(transforms.size());
  const int cols = std::min(panels, 4), rows = (panels + cols - 1) / cols;
  std::ostringstream gp;
  for (const std::string term : {"svg", "png"}) {
    if (term == "svg")
      gp << "set terminal svg size " << 380 * cols << "," << 300 * rows + 40 << " noenhanced font 'sans,10'\n";
    else
      gp << "set terminal pngcairo size " << 380 * cols << "," << 300 * rows + 40 << " noenhanced font 'sans,9'\n";
    gp << "set output " << gp_quote((figdir / (base + "." + term)).string()) << "\n";
    gp << "set multiplot layout " << rows << "," << cols << " title " << gp_quote(experiment + " - " + dataset) << "\n";
    gp << "set key top left font ',8'\nset grid\nset xlabel " << gp_quote(xlabel) << "\nset ylabel "
       << gp_quote(ylabel) << "\n";
    for (const auto& t : transforms) {
      gp << "set title " << gp_quote(t) << "\nplot ";
      bool first = true;
      for (size_t i = 0; i < mine.size(); ++i) {
        if (mine[i]->transform != t) continue;
        gp << (first ? "" : ", ") << gp_quote(dat.string()) << " index " << i << " with linespoints title "
           << gp_quote(mine[i]->series);
        first = false;
      }
      gp << "\n";
    }
    gp << "unset multiplot\nset output\n";
  }
  const fs::path script = figdir / (base + ".gp");
  std::ofstream(script) << gp.str();
  const std::string cmd = "gnuplot " + sh_quote(script.string()) + " 2>" + sh_quote((figdir / (base + ".log")).string());
  if (std::system(cmd.c_str()) != 0) spdlog::warn("gnuplot failed on {} (see {}.log)", script.string(), base);
  return base;
}

// Per-stage timing bars: mean seconds of each stage per series, stacked.
std::string timing_figure(const std::vector<StoredCell>& cells, const std::string& experiment, const fs::path& figdir) {
  std::map<std::string, std::map<std::string, std::pair<double, size_t>>> acc;  // series -> stage
  std::vector<std::string> stages;
  for (const auto& s : cells) {
    if (!s.result.ok || s.cell.experiment_name != experiment) continue;
    for (const auto& [stage, sec] : s.result.timings_s) {
      auto& a = acc[series_of(s.cell)][stage];
      a.first += sec;
      a.second++;
      if (std::find(stages.begin(), stages.end(), stage) == stages.end()) stages.push_back(stage);
    }
  }
  if (acc.empty()) return "";
  const std::string base = slug(experiment + "-timings");
  const fs::path dat = figdir / (base + ".dat");
  {
    std::ofstream d(dat);
    d << "series";
    for (const auto& st : stages) d << " " << st;
    d << "\n";
    for (const auto& [series, m] : acc) {
      d << series;
      for (const auto& st : stages) {
        const auto it = m.find(st);
        d << " " << (it == m.end() ? 0.0 : it->second.first / static_cast<double>(it->second.second));
      }
      d << "\n";
    }
  }
  std::ostringstream gp;
  const int w = std::max(500, 90 * static_cast<int>(acc.size()) + 200);
  for (const std::string term : {"svg", "png"}) {
    gp << (term == "svg" ? "set terminal svg size " : "set terminal pngcairo size ") << w << ",380 noenhanced font 'sans,10'\n";
    gp << "set output " << gp_quote((figdir / (base + "." + term)).string()) << "\n";
    gp << "set title " << gp_quote(experiment + ": mean seconds per stage (per cell, each side's preparation counted "
                                                "once)")
       << "\nset style data histograms\nset style histogram rowstacked\nset style fill solid 0.8 border -1\n"
       << "set boxwidth 0.7\nset ylabel 's'\nset xtics rotate by -30 font ',8'\nset key outside right\n";
    gp << "plot ";
    for (size_t i = 0; i < stages.size(); ++i)
      gp << (i ? ", " : "") << gp_quote(dat.string()) << " using " << i + 2 << (i == 0 ? ":xtic(1)" : "")
         << " title " << gp_quote(stages[i]);
    gp << "\nset output\n";
  }
  const fs::path script = figdir / (base + ".gp");
  std::ofstream(script) << gp.str();
  const std::string cmd = "gnuplot " + sh_quote(script.string()) + " 2>" + sh_quote((figdir / (base + ".log")).string());
  if (std::system(cmd.c_str()) != 0) spdlog::warn("gnuplot failed on {}", script.string());
  return base;
}

}  // namespace

namespace {
void add_verdict(VerdictCounts& v, const StoredCell& s) {
  const std::string& x = s.result.verdict;
  if (x == "ok") ++v.ok;
  else if (x == "weak") ++v.weak;
  else if (x == "failed") ++v.failed;
  else if (s.cell.kind == "alignment") ++v.unrecorded;
}
}  // namespace

VerdictCounts count_verdicts(const std::vector<StoredCell>& cells, const std::string& experiment) {
  VerdictCounts v;
  for (const auto& s : cells)
    if (s.result.ok && (experiment.empty() || s.cell.experiment_name == experiment)) add_verdict(v, s);
  return v;
}

namespace {
// "3 ok, 1 weak, 0 failed" (and the cells stored before verdicts, if any)
std::string verdict_text(const VerdictCounts& v) {
  std::string t = std::to_string(v.ok) + " ok, " + std::to_string(v.weak) + " weak, " + std::to_string(v.failed) +
                  " failed";
  if (v.unrecorded) t += " (" + std::to_string(v.unrecorded) + " stored before verdicts were recorded)";
  return t;
}
}  // namespace

void write_figures_and_report(const std::vector<StoredCell>& cells, const json& manifest, const std::string& dir) {
  const fs::path figdir = fs::path(dir) / "figures";
  fs::create_directories(figdir);
  const bool gnuplot = have_gnuplot();
  if (!gnuplot) spdlog::warn("gnuplot is not installed: no figures (scripts/setup installs gnuplot-nox)");
  std::ostringstream md;
  md << "# Study " << manifest.value("study", std::string()) << "\n\n";
  size_t ok = 0, failed = 0;
  for (const auto& c : cells) (c.result.ok ? ok : failed)++;
  md << "- cells: " << ok << " ran, " << failed << " failed to run";
  if (manifest.contains("wall_s")) md << "; wall time " << fmt(manifest["wall_s"].get<double>(), 1) << " s";
  if (manifest.contains("jobs")) md << " with " << manifest["jobs"] << " worker process(es)";
  if (const VerdictCounts v = count_verdicts(cells); v.recorded() || v.unrecorded)
    md << "\n- registration verdicts (DESIGN 9: weak = the result stands, one named motion hardly constrained): "
       << verdict_text(v);
  md << "\n- reglab " << manifest.value("reglab_version", std::string()) << ", revision "
     << manifest.value("git_revision", std::string()) << "; study hash " << manifest.value("study_hash", std::string())
     << "\n- numbers: `results.csv` (tidy rows), `results.sqlite` (store of record), `manifest.json`\n\n";

  // experiments in cell order, with their kind and sweep parameter
  std::vector<std::tuple<std::string, std::string, std::string>> experiments;
  for (const auto& c : cells) {
    const auto e = std::make_tuple(c.cell.experiment_name, c.cell.kind, c.cell.parameter);
    if (std::find(experiments.begin(), experiments.end(), e) == experiments.end()) experiments.push_back(e);
  }
  for (const auto& [name, kind_name, parameter] : experiments) {
    const StudyKind* kind = find_kind(kind_name);
    if (!kind) continue;
    const std::string metric = kind->figure_metric();
    auto curves = aggregate_curves(cells, metric);
    if (kind_name == "sequence")  // one line per configuration, with and without loop closure
      for (Curve c : aggregate_curves(cells, metric + "_loop")) {
        c.series += " + loop closure";
        curves.push_back(std::move(c));
      }
    md << "## " << name << " (" << kind_name << ")\n\n";
    const double xs = kind_name == "repeatability" || parameter.find("radius") != std::string::npos ? 100.0 : 1.0;
    const double ys = metric == "rmse" || metric == "cumulative_error" ? 100.0 : 1.0;
    std::set<std::string> datasets;
    for (const auto& c : curves)
      if (c.experiment == name) datasets.insert(c.dataset);
    if (datasets.empty())
      md << "No curve: " << (parameter.empty() && kind_name != "repeatability" ? "the experiment has no sweep. " : "")
         << "See results.csv.\n\n";
    for (const auto& ds : datasets) {
      if (!gnuplot) continue;
      const std::string base = curve_figure(curves, name, ds, kind->figure_ylabel(), kind->figure_xlabel(parameter),
                                            xs, ys, figdir);
      if (!base.empty())
        md << "### " << ds << "\n\n![" << name << " " << ds << "](figures/" << base << ".png)\n\n[svg](figures/"
           << base << ".svg)\n\n";
    }
    // secondary alignment numbers: mean RRE/RTE/recall per series and transform
    if (kind_name == "alignment") {
      md << "| dataset | transform | pipeline | mean RMSE (cm) | mean RRE (deg) | mean RTE (cm) | recall "
            "| verdicts ok / weak / failed |\n"
            "|---|---|---|---|---|---|---|---|\n";
      std::map<std::tuple<std::string, std::string, std::string>, std::array<double, 5>> acc;
      std::map<std::tuple<std::string, std::string, std::string>, VerdictCounts> verdicts;
      for (const auto& s : cells) {
        if (!s.result.ok || s.cell.experiment_name != name) continue;
        add_verdict(verdicts[{s.cell.dataset, s.cell.transform_label, series_of(s.cell)}], s);
        auto& a = acc[{s.cell.dataset, s.cell.transform_label, series_of(s.cell)}];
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
    }
    if (kind_name == "sequence") {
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
    }
    if (gnuplot) {
      const std::string t = timing_figure(cells, name, figdir);
      if (!t.empty()) md << "Stage timings:\n\n![timings](figures/" << t << ".png)\n\n";
    }
  }

  md << "## The paper's reference results beside ours\n\n"
        "Each claim of Amamra & Boumaza (DESIGN section 1), the paper's number, ours, and whether the paper's "
        "qualitative finding holds on our data. Curves are means over the data pairs (and repeats) of a dataset; "
        "\"best radius\" is the sweep value with the best mean.\n\n"
        "| claim | paper | ours | finding |\n|---|---|---|---|\n";
  for (const Finding& f : reference_findings(cells))
    md << "| " << f.claim << " | " << f.paper << " | " << f.ours << " | "
       << (f.verdict == "does not hold" ? "**does not hold**" : f.verdict) << " |\n";
  if (failed) {
    md << "\n## Failed cells\n\n";
    for (const auto& c : cells)
      if (!c.result.ok)
        md << "- `" << c.cell.id << "` " << c.cell.experiment_name << ", " << c.cell.dataset << " " << c.cell.frame
           << ", " << c.cell.transform_label << ", " << series_of(c.cell) << ": " << c.result.reason << "\n";
  }
  std::ofstream((fs::path(dir) / "report.md").string()) << md.str();
}

}  // namespace reglab
