#pragma once
// The experiment-kind extension point (DESIGN 6). A kind is one file under
// core/src/study/kinds/: a class derived from StudyKind and one
// REGLAB_STUDY_KIND line registering it. It parses its own options, says which
// data shapes it runs, runs a cell, and tells the report how to draw it, what to
// print after its figures and which of the paper's findings it measures (the
// paper's numbers are in paper.hpp). Spec parsing, cells, the store, workers,
// shards, merge and the report need nothing else.
#include <yaml-cpp/yaml.h>

#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "reglab/engine/study.hpp"

namespace reglab {

class StudyCache;

struct CellInput {
  const StudySpec& spec;
  const ExperimentSpec& experiment;
  const Cell& cell;
  const PipelineSpec& pipeline;  // with the sweep value and the cell seed applied
  const Registry& registry;
  StudyCache& cache;
};

// An option's YAML node: the experiment's own key, else the top-level default
// (an invalid node when neither).
using OptionLookup = std::function<YAML::Node(const std::string& key)>;

class StudyKind {
 public:
  virtual ~StudyKind() = default;
  virtual std::string name() const = 0;

  // ---- the study file
  // The keys of this kind's options (an experiment's, or top-level defaults).
  virtual std::vector<std::string> option_keys() const { return {}; }
  // Reads them (InputError at the offending node); never returns null.
  virtual std::shared_ptr<const KindOptions> parse_options(const OptionLookup& get, const std::string& file) const = 0;
  // The data shapes (`pairs:`) it runs.
  virtual bool runs(DataEntry::Pairs shape) const = 0;
  // which pipeline stages make a cell of this kind different (the others are not
  // part of its id, so e.g. repeatability cells do not multiply over refiners)
  virtual bool uses_stage(const std::string& stage) const = 0;
  // InputError (with the experiment's location) for what the kind cannot run
  virtual void validate(const ExperimentSpec& e, const StudySpec& study, const std::string& file,
                        const Registry& registry) const = 0;
  // kind parameters that enter every cell's id
  virtual nlohmann::json config(const ExperimentSpec& e) const = 0;
  // A dimension of the cross-product the kind adds (label, config entering the
  // cell id); one unlabelled variant with a null config = no extra dimension, and
  // then the cell ids are those of a kind without the hook.
  struct Variant {
    std::string label;
    nlohmann::json config;
  };
  virtual std::vector<Variant> variants(const ExperimentSpec&) const { return {{"", nullptr}}; }

  // ---- running
  // rough seconds of one cell on a 2-core machine (for `reglab validate`)
  virtual double estimate_seconds(const StudySpec& spec, const Cell& cell) const = 0;
  virtual CellResult run(const CellInput& in) const = 0;
  // whether its cells record a registration verdict (CellResult::verdict)
  virtual bool records_verdict() const { return false; }

  // ---- results and the report
  // what a row's x is called in results.csv (the sweep parameter unless the kind's curve has its own x)
  virtual std::string x_parameter(const Cell& cell) const { return cell.parameter; }
  // the figure: metric on y, its label, and the x label ("" = the sweep)
  virtual std::string figure_metric() const = 0;
  virtual std::string figure_ylabel() const = 0;
  virtual std::string figure_xlabel(const std::string& sweep_parameter) const = 0;
  // factors from SI to the figure's units (metres to cm for radii, eps, errors)
  virtual double figure_x_scale(const std::string& sweep_parameter) const {
    return sweep_parameter.find("radius") != std::string::npos ? 100.0 : 1.0;
  }
  virtual double figure_y_scale() const { return 1.0; }
  // true when the curve is over the sweep (no sweep: no curve)
  virtual bool curve_over_sweep() const { return true; }
  // the figure's curves (default: aggregate_curves of figure_metric)
  virtual std::vector<Curve> figure_curves(const std::vector<StoredCell>& cells) const;
  // the report's text after the figures of one experiment
  virtual void write_section(const std::vector<StoredCell>&, const std::string& /*experiment*/, std::ostream&) const {}
  // the paper's findings this kind measures, for the reference table
  virtual std::vector<Finding> findings(const std::vector<StoredCell>&) const { return {}; }
  // one sentence on why its findings differ between `exact_copy` and `moved_copy`
  virtual std::string protocol_note() const { return ""; }
};

const StudyKind* find_kind(const std::string& name);
std::vector<std::string> kind_names();
// every option key of every kind (valid experiment and top-level keys)
std::vector<std::string> kind_option_keys();

// Registers a kind (REGLAB_STUDY_KIND); `order` places it in kind_names() and in
// the report's reference table.
struct KindRegistration {
  KindRegistration(int order, std::unique_ptr<StudyKind> kind);
};
#define REGLAB_STUDY_KIND(ORDER, CLASS) \
  const ::reglab::KindRegistration reglab_study_kind_##CLASS { ORDER, std::make_unique<CLASS>() }

// The kind's own options of an experiment.
template <class Options>
const Options& options_of(const ExperimentSpec& e) {
  const auto* o = dynamic_cast<const Options*>(e.options.get());
  if (!o) throw RuntimeError("experiment '" + e.name + "' has no options of kind '" + e.kind + "'");
  return *o;
}

// An integer option >= min (InputError at the node otherwise).
long long yaml_integer(const YAML::Node& n, const std::string& file, const std::string& key, long long min);
// A boolean option: true/on/yes or false/off/no.
bool yaml_boolean(const YAML::Node& n, const std::string& file, const std::string& key);

// Checks shared by kinds: every pipeline has the stages; no scale transform.
void need_stages(const ExperimentSpec& e, const std::string& file, const std::vector<std::string>& stages);
void no_scale(const ExperimentSpec& e);

}  // namespace reglab
