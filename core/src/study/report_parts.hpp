#pragma once
// What kinds use to write their report sections and read their findings from the
// curves (defined in report.cpp).
#include <cmath>
#include <functional>
#include <ostream>
#include <set>
#include <string>
#include <vector>

#include "reglab/engine/study.hpp"

namespace reglab {

// "0.123" ("n/a" when not finite)
std::string fmt(double v, int digits = 3);
// A length in metres written in millimetres, two decimals: "1.25 mm".
std::string fmt_mm(double m);
// A finding about one dataset: claim "[dataset] what".
Finding finding(const std::string& dataset, const std::string& what, const std::string& paper, const std::string& ours,
                const std::string& verdict);
// "holds", "does not hold", "not measured"
std::string verdict(bool measured, bool holds);

// Mean of curves' y over the transforms matching a predicate, per x, for one
// series of one dataset (weighted by the cells behind each mean).
struct Pooled {
  std::vector<double> x, y;
};
Pooled pool(const std::vector<Curve>& curves, const std::string& dataset, const std::string& series,
            const std::function<bool(const std::string&)>& transform_pred);
double value_at(const Pooled& p, double x);          // NaN when x is not a point of the curve
double first_x_reaching(const Pooled& p, double level);  // NaN when never
double mean_of(const Pooled& p);
size_t argmax(const Pooled& p);
double min_of(const Pooled& p);
inline bool any_transform(const std::string&) { return true; }
bool is_rot5(const std::string& transform_label);
bool is_translate(const std::string& transform_label);

std::set<std::string> datasets_of(const std::vector<Curve>& curves);
std::set<std::string> series_of_curves(const std::vector<Curve>& curves, const std::string& dataset);
// The report's table of one experiment's curve points: per (dataset, transform,
// series, sweep value) the cells behind it, `metric` at the cell's x as mean ± sd
// ("" = none), and the mean of each count row (key points, correspondences).
void write_curve_counts(const std::vector<StoredCell>& cells, const std::string& experiment, const std::string& metric,
                        const std::vector<std::string>& counts, double x_scale, std::ostream& md);

// The sweep parameter of an experiment's cells ("" without a sweep).
std::string sweep_parameter_of(const std::vector<StoredCell>& cells, const std::string& experiment);

// Mean of a scalar row (no x) over the ok cells of one experiment, dataset and series.
double scalar_mean(const std::vector<StoredCell>& cells, const std::string& experiment, const std::string& dataset,
                   const std::string& series, const std::string& metric);

}  // namespace reglab
