// The table of experiment kinds (each kind registers itself from its file under
// kinds/), the checks they share, and running one cell.
#include <sys/resource.h>

#include <algorithm>

#include "frames.hpp"
#include "kind.hpp"

using nlohmann::json;

namespace reglab {

namespace {

struct Entry {
  int order;
  std::unique_ptr<StudyKind> kind;
};

std::vector<Entry>& table() {
  static std::vector<Entry> t;
  return t;
}

// Peak resident set of this process so far (the worker's, so an upper bound for the cell).
long peak_rss_kb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

}  // namespace

KindRegistration::KindRegistration(int order, std::unique_ptr<StudyKind> kind) {
  auto& t = table();
  const auto at = std::find_if(t.begin(), t.end(), [&](const Entry& e) { return e.order > order; });
  t.insert(at, Entry{order, std::move(kind)});
}

const StudyKind* find_kind(const std::string& name) {
  for (const auto& e : table())
    if (e.kind->name() == name) return e.kind.get();
  return nullptr;
}

std::vector<std::string> kind_names() {
  std::vector<std::string> v;
  for (const auto& e : table()) v.push_back(e.kind->name());
  return v;
}

std::vector<std::string> kind_option_keys() {
  std::vector<std::string> v;
  for (const auto& e : table())
    for (const auto& k : e.kind->option_keys())
      if (std::find(v.begin(), v.end(), k) == v.end()) v.push_back(k);
  return v;
}

std::vector<Curve> StudyKind::figure_curves(const std::vector<StoredCell>& cells) const {
  return aggregate_curves(cells, figure_metric());
}

void need_stages(const ExperimentSpec& e, const std::string& file, const std::vector<std::string>& stages) {
  for (const PipelineSpec& p : e.pipelines)
    for (const auto& s : stages) {
      const bool has = s == "detector" ? p.detector.has_value()
                       : s == "descriptor" ? p.descriptor.has_value()
                       : s == "aligner" ? p.aligner.has_value()
                                        : p.refiner.has_value();
      if (!has)
        throw InputError("kind '" + e.kind + "' needs a " + s + ", and pipeline '" + p.name + "' has none",
                         "add a " + s + " to the matrix base or its list", e.where.file.empty() ? Location{file} : e.where);
    }
}

void no_scale(const ExperimentSpec& e) {
  for (const auto& t : e.transforms)
    if (t.type == TransformSpec::Type::Scale)
      throw InputError("kind '" + e.kind + "' measures rigid registration; a scale transform has no rigid ground truth",
                       "use scale only in repeatability experiments", t.where);
}

CellResult run_cell(const StudySpec& spec, const Cell& cell, const Registry& registry, StudyCache& cache) {
  const auto t0 = Clock::now();
  CellResult r;
  try {
    const PipelineSpec p = cell_pipeline(spec, cell, registry);
    const ExperimentSpec& e = spec.experiments[cell.experiment];
    r = find_kind(e.kind)->run({spec, e, cell, p, registry, cache});
  } catch (const std::exception& ex) {
    r = CellResult{};
    r.ok = false;
    r.reason = ex.what();
  }
  r.seconds = seconds_since(t0);
  r.peak_rss_kb = peak_rss_kb();
  return r;
}

}  // namespace reglab
