#include "reglab/support/robust_kernel.hpp"

#include <cmath>
#include <stdexcept>

namespace reglab::support {

namespace {

using Weight = double (*)(double, double);

double none(double, double) { return 1.0; }

double huber(double r, double k) {
  const double a = std::abs(r);
  return a <= k ? 1.0 : k / a;
}

double tukey(double r, double k) {
  const double a = std::abs(r);
  if (a >= k) return 0.0;
  const double u = 1.0 - (a / k) * (a / k);
  return u * u;
}

double cauchy(double r, double k) { return 1.0 / (1.0 + (r / k) * (r / k)); }

double geman_mcclure(double r, double k) {
  const double u = k * k / (k * k + r * r);
  return u * u;
}

double welsch(double r, double k) { return std::exp(-(r / k) * (r / k)); }

struct Entry {
  const char* name;
  Weight weight;
};
constexpr Entry kKernels[] = {{"none", none},     {"huber", huber},   {"tukey", tukey},
                              {"cauchy", cauchy}, {"geman_mcclure", geman_mcclure}, {"welsch", welsch}};

Weight weight_of(const std::string& name) {
  for (const Entry& e : kKernels)
    if (name == e.name) return e.weight;
  throw std::invalid_argument("unknown robust kernel '" + name + "'");
}

}  // namespace

RobustKernel::RobustKernel(const std::string& name, double scale) : name_(name), scale_(scale), weight_(weight_of(name)) {}

const std::vector<std::string>& RobustKernel::names() {
  static const std::vector<std::string> all = [] {
    std::vector<std::string> v;
    for (const Entry& e : kKernels) v.emplace_back(e.name);
    return v;
  }();
  return all;
}

void RobustEstimator::add(const IcpPair& pair, double w, IcpAccumulator& a) const {
  // without a kernel the residual is not computed (for GICP it costs a 3x3
  // inverse per pair); w * 1 is w, so the sums are the same to the bit
  const double weight = kernel_.is_none() ? w : w * kernel_.weight(inner_.residual(pair));
  if (!(weight > 0)) return;
  inner_.add(pair, weight, a);
  ++a.pairs;
}

}  // namespace reglab::support
