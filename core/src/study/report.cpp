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

#include "kind.hpp"
#include "report_parts.hpp"
#include "study_internal.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace reglab {

std::string series_of(const Cell& c) {
  // the aligner is named unless it is the paper's sample consensus (ransac),
  // which every paper series shares: "iss3d-fpfh-icp_point_to_plane" beside
  // "iss3d-fpfh-fgr-icp_point_to_plane"
  const std::string aligner = c.aligner == "ransac" ? std::string() : c.aligner;
  std::string s;
  for (const std::string* p : {&c.detector, &c.descriptor, &aligner, &c.refiner})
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

}  // namespace

std::string fmt_mm(double m) { return fmt(m * 1000, 2) + " mm"; }

std::string fmt(double v, int digits) {
  if (!std::isfinite(v)) return "n/a";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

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
      const StudyKind* kind = find_kind(c.kind);
      t.parameter = !r.x ? "" : kind ? kind->x_parameter(c) : c.parameter;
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
  // (experiment, dataset, transform, series) -> x -> values; std::map keeps the order stable
  using Key = std::tuple<std::string, std::string, std::string, std::string>;
  std::map<Key, std::map<double, std::vector<double>>> acc;
  std::map<Key, std::string> kinds;
  for (const auto& s : cells) {
    if (!s.result.ok) continue;
    const Cell& c = s.cell;
    const auto key = std::make_tuple(c.experiment_name, c.dataset, c.transform_label, series_of(c));
    for (const auto& r : s.result.rows) {
      if (r.metric != metric || !r.x || !std::isfinite(r.value)) continue;
      acc[key][*r.x].push_back(r.value);
      kinds[key] = c.kind;
    }
  }
  std::vector<Curve> out;
  for (const auto& [key, xs] : acc) {
    Curve c;
    std::tie(c.experiment, c.dataset, c.transform, c.series) = key;
    c.kind = kinds[key];
    c.metric = metric;
    for (const auto& [x, values] : xs) {
      double sum = 0;
      for (double v : values) sum += v;
      const double n = static_cast<double>(values.size()), mean = sum / n;
      double ss = 0;
      for (double v : values) ss += (v - mean) * (v - mean);
      c.x.push_back(x);
      c.mean.push_back(mean);
      c.sd.push_back(values.size() > 1 ? std::sqrt(ss / (n - 1)) : 0.0);
      c.n.push_back(values.size());
    }
    out.push_back(std::move(c));
  }
  return out;
}

// ---- reading curves (report_parts.hpp) ------------------------------------------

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

Finding finding(const std::string& dataset, const std::string& what, const std::string& paper, const std::string& ours,
                const std::string& verdict) {
  return {"[" + dataset + "] " + what, paper, ours, verdict, dataset, what, ""};
}

std::vector<Finding> reference_findings(const std::vector<StoredCell>& cells) {
  std::vector<Finding> out;
  for (const auto& name : kind_names())
    for (Finding& f : find_kind(name)->findings(cells)) {
      f.kind = name;
      if (f.what.empty()) f.what = f.claim;
      out.push_back(std::move(f));
    }
  return out;
}

namespace {

// A dataset's protocol (`pairs:`) and source (plugin and parameters), from its cells' configs.
struct DatasetShape {
  std::string pairs, source;
};
std::vector<std::pair<std::string, DatasetShape>> dataset_shapes(const std::vector<StoredCell>& cells) {
  std::vector<std::pair<std::string, DatasetShape>> out;
  for (const auto& s : cells) {
    if (std::any_of(out.begin(), out.end(), [&](const auto& d) { return d.first == s.cell.dataset; })) continue;
    const json cfg = json::parse(s.cell.config, nullptr, false);
    if (cfg.is_discarded() || !cfg.contains("data")) continue;
    out.push_back({s.cell.dataset, {cfg["data"].value("pairs", std::string()), cfg["data"]["source"].dump()}});
  }
  return out;
}

}  // namespace

std::vector<ProtocolFinding> protocol_findings(const std::vector<StoredCell>& cells) {
  std::vector<ProtocolFinding> out;
  const auto shapes = dataset_shapes(cells);
  const auto findings = reference_findings(cells);
  for (const auto& shape : shapes) {
    // not a structured binding: C++17 lambdas cannot capture those (clang)
    const auto& exact = shape.first;
    const auto& e = shape.second;
    if (e.pairs != "exact_copy") continue;
    const auto moved = std::find_if(shapes.begin(), shapes.end(), [&](const auto& d) {
      return d.second.pairs == "moved_copy" && d.second.source == e.source;
    });
    if (moved == shapes.end()) continue;
    std::vector<std::string> order;  // the findings of either dataset, in the table's order
    for (const Finding& f : findings)
      if ((f.dataset == exact || f.dataset == moved->first) && std::find(order.begin(), order.end(), f.what) == order.end())
        order.push_back(f.what);
    for (const std::string& what : order) {
      ProtocolFinding p;
      p.source = exact + " / " + moved->first;
      p.what = what;
      p.exact = p.moved = "not in this study";
      p.exact_verdict = p.moved_verdict = "not measured";
      std::string kind;
      for (const Finding& f : findings) {
        if (f.what != what || (f.dataset != exact && f.dataset != moved->first)) continue;
        p.paper = f.paper;
        kind = f.kind;
        (f.dataset == exact ? p.exact : p.moved) = f.ours;
        (f.dataset == exact ? p.exact_verdict : p.moved_verdict) = f.verdict;
      }
      const bool both = p.exact_verdict != "not measured" && p.moved_verdict != "not measured";
      if (both && p.exact_verdict != p.moved_verdict)
        if (const StudyKind* k = find_kind(kind)) p.why = k->protocol_note();
      out.push_back(std::move(p));
    }
  }
  return out;
}

std::string sweep_parameter_of(const std::vector<StoredCell>& cells, const std::string& experiment) {
  for (const auto& s : cells)
    if (s.cell.experiment_name == experiment) return s.cell.parameter;
  return "";
}

void write_curve_counts(const std::vector<StoredCell>& cells, const std::string& experiment, const std::string& metric,
                        const std::vector<std::string>& counts, double x_scale, std::ostream& md) {
  // (dataset, transform, series, sweep value) -> metric values, count sums, cells
  using Key = std::tuple<std::string, std::string, std::string, double>;
  struct Acc {
    std::vector<double> values;
    std::vector<double> sums;
    size_t cells = 0;
  };
  std::map<Key, Acc> acc;
  for (const auto& s : cells) {
    if (!s.result.ok || s.cell.experiment_name != experiment) continue;
    const Key k{s.cell.dataset, s.cell.transform_label, series_of(s.cell), s.cell.x ? *s.cell.x : std::nan("")};
    Acc& a = acc[k];
    a.sums.resize(counts.size(), 0.0);
    ++a.cells;
    for (const auto& r : s.result.rows) {
      if (!metric.empty() && r.metric == metric && r.x == s.cell.x && std::isfinite(r.value)) a.values.push_back(r.value);
      for (size_t i = 0; i < counts.size(); ++i)
        if (r.metric == counts[i] && std::isfinite(r.value)) a.sums[i] += r.value;
    }
  }
  if (acc.empty()) return;
  md << "Per point of each curve: the cells behind it (data pairs, seeds, repeats)"
     << (metric.empty() ? "" : ", " + metric + " (SI units) as mean ± sample standard deviation over them")
     << ", and the mean "
     << "counts.\n\n| dataset | transform | series | x | cells |" << (metric.empty() ? "" : " " + metric + " |");
  for (const auto& c : counts) md << " " << c << " |";
  md << "\n|---|---|---|---|---|" << (metric.empty() ? "" : "---|");
  for (size_t i = 0; i < counts.size(); ++i) md << "---|";
  md << "\n";
  for (const auto& [k, a] : acc) {
    const double x = std::get<3>(k);
    md << "| " << std::get<0>(k) << " | " << std::get<1>(k) << " | " << std::get<2>(k) << " | "
       << (std::isfinite(x) ? fmt(x * x_scale, 2) : "-") << " | " << a.cells << " |";
    if (!metric.empty()) {
      double sum = 0, ss = 0;
      for (double v : a.values) sum += v;
      const double n = static_cast<double>(a.values.size()), mean = sum / n;
      for (double v : a.values) ss += (v - mean) * (v - mean);
      // significant digits, not decimals: RMSEs are in metres and can be a tenth of a millimetre
      const auto sig = [](double v) {
        char buf[40];
        std::snprintf(buf, sizeof buf, "%.3g", v);
        return std::string(buf);
      };
      md << " " << sig(mean) << " ± " << sig(a.values.size() > 1 ? std::sqrt(ss / (n - 1)) : 0.0) << " |";
    }
    for (double sum : a.sums) md << " " << fmt(sum / static_cast<double>(a.cells), 1) << " |";
    md << "\n";
  }
  md << "\n";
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

void add_verdict(VerdictCounts& v, const StoredCell& s) {
  const std::string& x = s.result.verdict;
  const StudyKind* kind = find_kind(s.cell.kind);
  if (x == "ok") ++v.ok;
  else if (x == "weak") ++v.weak;
  else if (x == "failed") ++v.failed;
  else if (kind && kind->records_verdict()) ++v.unrecorded;
}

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
    const auto curves = kind->figure_curves(cells);
    md << "## " << name << " (" << kind_name << ")\n\n";
    std::set<std::string> datasets;
    for (const auto& c : curves)
      if (c.experiment == name) datasets.insert(c.dataset);
    if (datasets.empty())
      md << "No curve: " << (parameter.empty() && kind->curve_over_sweep() ? "the experiment has no sweep. " : "")
         << "See results.csv.\n\n";
    for (const auto& ds : datasets) {
      if (!gnuplot) continue;
      const std::string base = curve_figure(curves, name, ds, kind->figure_ylabel(), kind->figure_xlabel(parameter),
                                            kind->figure_x_scale(parameter), kind->figure_y_scale(), figdir);
      if (!base.empty())
        md << "### " << ds << "\n\n![" << name << " " << ds << "](figures/" << base << ".png)\n\n[svg](figures/"
           << base << ".svg)\n\n";
    }
    kind->write_section(cells, name, md);
    if (gnuplot) {
      const std::string t = timing_figure(cells, name, figdir);
      if (!t.empty()) md << "Stage timings:\n\n![timings](figures/" << t << ".png)\n\n";
    }
  }

  if (const auto protocol = protocol_findings(cells); !protocol.empty()) {
    md << "## The paper's protocol beside ours\n\n"
          "Each finding on a copy of one capture under both protocols: `exact_copy` is the paper's (the copy is the "
          "preprocessed frame moved point for point, its key points are the source's moved, a match is correct when it "
          "pairs a key point with its own image); `moved_copy` is ours (the copy is moved first and preprocessed after, "
          "so a voxel grid resamples it; key points are detected on it and a match is correct within tau).\n\n"
          "| copies | claim | paper | ours, exact_copy | finding | ours, moved_copy | finding | why they differ |\n"
          "|---|---|---|---|---|---|---|---|\n";
    const auto bold = [](const std::string& v) { return v == "does not hold" ? "**does not hold**" : v; };
    for (const ProtocolFinding& p : protocol)
      md << "| " << p.source << " | " << p.what << " | " << p.paper << " | " << p.exact << " | " << bold(p.exact_verdict)
         << " | " << p.moved << " | " << bold(p.moved_verdict) << " | " << p.why << " |\n";
    md << "\n";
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
