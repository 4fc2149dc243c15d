#include "reglab/params.hpp"

#include "reglab/input_output.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace reglab {

const char* to_string(ParamType t) {
  switch (t) {
    case ParamType::Bool: return "bool";
    case ParamType::Int: return "int";
    case ParamType::Double: return "double";
    case ParamType::Length: return "length";
    case ParamType::Angle: return "angle";
    case ParamType::String: return "string";
    case ParamType::Enum: return "enum";
    case ParamType::List: return "list";
  }
  return "?";
}

namespace {

std::string trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

// Splits "3.5cm" into 3.5 and "cm". Returns false when there is no leading number.
bool split_number(const std::string& text, double& number, std::string& suffix) {
  const std::string t = trim(text);
  if (t.empty()) return false;
  const char* begin = t.c_str();
  char* end = nullptr;
  number = std::strtod(begin, &end);
  if (end == begin) return false;
  suffix = trim(std::string(end));
  std::transform(suffix.begin(), suffix.end(), suffix.begin(), [](unsigned char c) { return std::tolower(c); });
  return std::isfinite(number);
}

std::string fmt_double(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

}  // namespace

std::string fmt_length_m(double metres) {
  // three significant digits in a unit that keeps them readable: no "0.000000 m"
  const double a = std::abs(metres);
  std::ostringstream os;
  os.precision(3);
  if (a == 0) os << "0 m";
  else if (a < 1e-7) os << metres << " m";  // numerical noise (an exact fit): plain scientific
  else if (a < 1e-3) os << metres * 1e6 << " um";
  else if (a < 1.0) os << metres * 1e3 << " mm";
  else if (a < 999.5) os << metres << " m";  // from 1000 m (three digits) on: km, not "1e+03 m"
  else os << metres / 1e3 << " km";
  return os.str();
}

std::string Length::str() const { return in_resolution ? fmt_double(value) + "res" : fmt_double(value) + "m"; }

Length parse_length(const std::string& text, const Location& where) {
  double v = 0;
  std::string unit;
  const std::string fix = "write a length such as 0.03, 3cm, 30mm, 0.03m or 6res (6 x the cloud resolution)";
  if (!split_number(text, v, unit)) throw InputError("'" + text + "' is not a length", fix, where);
  if (unit.empty() || unit == "m") return {v, false};
  if (unit == "cm") return {v / 100.0, false};
  if (unit == "mm") return {v / 1000.0, false};
  if (unit == "res") return {v, true};
  throw InputError("unknown length unit '" + unit + "' in '" + text + "'", fix, where);
}

double parse_angle(const std::string& text, const Location& where) {
  double v = 0;
  std::string unit;
  const std::string fix = "write an angle such as 30deg, 0.5rad or 30 (degrees)";
  if (!split_number(text, v, unit)) throw InputError("'" + text + "' is not an angle", fix, where);
  if (unit.empty() || unit == "deg") return v * M_PI / 180.0;
  if (unit == "rad") return v;
  throw InputError("unknown angle unit '" + unit + "' in '" + text + "'", fix, where);
}

static size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t sub = prev[j - 1] + (std::tolower(a[i - 1]) == std::tolower(b[j - 1]) ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string did_you_mean(const std::string& word, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = std::string::npos;
  for (const auto& c : candidates) {
    size_t d = edit_distance(word, c);
    // a candidate containing the word (or the reverse) is a good guess too
    if (c.find(word) != std::string::npos || word.find(c) != std::string::npos) d = std::min<size_t>(d, 2);
    if (d < best_d) best_d = d, best = c;
  }
  const size_t limit = std::max<size_t>(2, word.size() / 3);
  return best_d <= limit ? best : std::string();
}

// ---- specs -----------------------------------------------------------------

std::string value_to_string(const ParamValue& v) {
  struct V {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(long long i) const { return std::to_string(i); }
    std::string operator()(double d) const { return fmt_double(d); }
    std::string operator()(const Length& l) const { return l.str(); }
    std::string operator()(const std::string& s) const { return s; }
    std::string operator()(const std::vector<std::string>& l) const {
      std::string s = "[";
      for (size_t i = 0; i < l.size(); ++i) s += (i ? ", " : "") + l[i];
      return s + "]";
    }
  };
  return std::visit(V{}, v);
}

std::string ParamSpec::default_str() const {
  if (type == ParamType::Angle) return fmt_double(std::get<double>(default_value) * 180.0 / M_PI) + "deg";
  return value_to_string(default_value);
}

std::string ParamSpec::range_str() const {
  if (type == ParamType::Enum) {
    std::string s;
    for (size_t i = 0; i < choices.size(); ++i) s += (i ? "|" : "") + choices[i];
    return s;
  }
  if (!min && !max) return {};
  const double k = type == ParamType::Angle ? 180.0 / M_PI : 1.0;
  const std::string u = type == ParamType::Length ? "m" : type == ParamType::Angle ? "deg" : unit;
  std::string lo = min ? fmt_double(*min * k) : "-inf", hi = max ? fmt_double(*max * k) : "inf";
  return "[" + lo + ", " + hi + "]" + (u.empty() ? "" : " " + u);
}

ParamSpec p_bool(std::string name, bool def, std::string doc) {
  return {std::move(name), ParamType::Bool, def, {}, {}, "", std::move(doc), {}};
}
ParamSpec p_int(std::string name, long long def, std::optional<double> min, std::optional<double> max,
                std::string doc) {
  return {std::move(name), ParamType::Int, def, min, max, "", std::move(doc), {}};
}
ParamSpec p_double(std::string name, double def, std::optional<double> min, std::optional<double> max,
                   std::string doc, std::string unit) {
  return {std::move(name), ParamType::Double, def, min, max, std::move(unit), std::move(doc), {}};
}
ParamSpec p_length(std::string name, const std::string& def, std::optional<double> min_m,
                   std::optional<double> max_m, std::string doc) {
  return {std::move(name), ParamType::Length, parse_length(def), min_m, max_m, "m", std::move(doc), {}};
}
ParamSpec p_angle(std::string name, const std::string& def, std::optional<double> min_deg,
                  std::optional<double> max_deg, std::string doc) {
  auto rad = [](std::optional<double> d) -> std::optional<double> {
    if (!d) return std::nullopt;
    return *d * M_PI / 180.0;
  };
  return {std::move(name), ParamType::Angle, parse_angle(def), rad(min_deg), rad(max_deg), "deg", std::move(doc), {}};
}
ParamSpec p_string(std::string name, std::string def, std::string doc) {
  return {std::move(name), ParamType::String, std::move(def), {}, {}, "", std::move(doc), {}};
}
ParamSpec p_enum(std::string name, std::string def, std::vector<std::string> choices, std::string doc) {
  return {std::move(name), ParamType::Enum, std::move(def), {}, {}, "", std::move(doc), std::move(choices)};
}
ParamSpec p_list(std::string name, std::vector<std::string> def, std::string doc) {
  return {std::move(name), ParamType::List, std::move(def), {}, {}, "", std::move(doc), {}};
}

// ---- table -----------------------------------------------------------------

ParamTable::ParamTable(std::initializer_list<ParamSpec> specs) : specs_(specs) {}

const ParamSpec* ParamTable::find(const std::string& name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

std::vector<std::string> ParamTable::names() const {
  std::vector<std::string> n;
  for (const auto& s : specs_) n.push_back(s.name);
  return n;
}

Params ParamTable::defaults() const {
  Params p;
  for (const auto& s : specs_) p.set_value(s.name, s.default_value, false);
  return p;
}

static void check_range(const ParamSpec& spec, double v, const std::string& shown, const Location& where) {
  const bool low = spec.min && v < *spec.min, high = spec.max && v > *spec.max;
  if (low || high)
    throw InputError("'" + spec.name + "' = " + shown + " is out of range " + spec.range_str(),
                     "choose a value in " + spec.range_str(), where);
}

ParamValue ParamTable::parse_value(const ParamSpec& spec, const std::string& raw, const Location& where) const {
  const std::string text = trim(raw);
  const std::string what = "'" + spec.name + "' expects " + std::string(to_string(spec.type));
  switch (spec.type) {
    case ParamType::Bool: {
      std::string t = text;
      std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
      if (t == "true" || t == "yes" || t == "on" || t == "1") return true;
      if (t == "false" || t == "no" || t == "off" || t == "0") return false;
      throw InputError(what + ", got '" + text + "'", "write true or false", where);
    }
    case ParamType::Int: {
      char* end = nullptr;
      errno = 0;
      const long long v = std::strtoll(text.c_str(), &end, 10);
      if (text.empty() || *end != '\0' || errno == ERANGE)
        throw InputError(what + " (an integer), got '" + text + "'", "write a whole number", where);
      check_range(spec, static_cast<double>(v), text, where);
      return v;
    }
    case ParamType::Double: {
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (text.empty() || *end != '\0' || !std::isfinite(v))
        throw InputError(what + " (a number), got '" + text + "'", "write a finite number such as 0.5", where);
      check_range(spec, v, text, where);
      return v;
    }
    case ParamType::Length: {
      Length l = parse_length(text, where);
      if (l.in_resolution) {
        if (l.value <= 0)
          throw InputError("'" + spec.name + "' = " + text + " must be positive", "write e.g. 6res", where);
        // no real cloud is sampled finer than a micrometre, so a multiple
        // over max / 1 um is out of range whatever the cloud (1e9res would run
        // for minutes before anything could check it against the resolution)
        constexpr double kFinestResolution = 1e-6;
        if (spec.max && l.value * kFinestResolution > *spec.max)
          throw InputError("'" + spec.name + "' = " + text + " is out of range " + spec.range_str() +
                               " for any cloud resolution",
                           "write a few res (e.g. 6res) or a length in metres within " + spec.range_str(), where);
      } else {
        check_range(spec, l.value, text, where);
      }
      return l;
    }
    case ParamType::Angle: {
      const double r = parse_angle(text, where);
      check_range(spec, r, text, where);
      return r;
    }
    case ParamType::String: return text;
    case ParamType::Enum: {
      if (std::find(spec.choices.begin(), spec.choices.end(), text) != spec.choices.end()) return text;
      const std::string guess = did_you_mean(text, spec.choices);
      throw InputError("'" + spec.name + "' = '" + text + "' is not one of " + spec.range_str(),
                       guess.empty() ? "choose one of " + spec.range_str() : "did you mean '" + guess + "'?", where);
    }
    case ParamType::List: return std::vector<std::string>{text};
  }
  return text;
}

ParamValue ParamTable::parse_list(const ParamSpec& spec, const std::vector<std::string>& items,
                                  const Location& where) const {
  if (spec.type != ParamType::List)
    throw InputError("'" + spec.name + "' expects " + to_string(spec.type) + ", got a list",
                     "write a single value", where);
  return items;
}

const ParamSpec& ParamTable::require(const std::string& key, const Location& where, const std::string& context) const {
  if (const ParamSpec* s = find(key)) return *s;
  const std::string guess = did_you_mean(key, names());
  std::string known;
  for (const auto& n : names()) known += (known.empty() ? "" : ", ") + n;
  const std::string in = context.empty() ? "" : " for " + context;
  throw InputError("unknown parameter '" + key + "'" + in,
                   guess.empty() ? (known.empty() ? "this plugin takes no parameters" : "known parameters: " + known)
                                 : "did you mean '" + guess + "'? (known: " + known + ")",
                   where);
}

void ParamTable::set(Params& params, const std::string& key, const std::string& text, const Location& where,
                     const std::string& context) const {
  const ParamSpec& spec = require(key, where, context);
  params.set_value(key, parse_value(spec, text, where), true);
}

void ParamTable::set_list(Params& params, const std::string& key, const std::vector<std::string>& items,
                          const Location& where, const std::string& context) const {
  const ParamSpec& spec = require(key, where, context);
  params.set_value(key, parse_list(spec, items, where), true);
}

void check_resolved_lengths(const ParamTable& table, const Params& params, double resolution, const Location& where,
                            const std::string& context) {
  if (!(resolution > 0)) return;
  for (const auto& spec : table.specs()) {
    if (spec.type != ParamType::Length || !params.has(spec.name)) continue;
    const Length l = params.length(spec.name);
    if (!l.in_resolution) continue;
    const double m = l.metres(resolution);
    if ((spec.min && m < *spec.min) || (spec.max && m > *spec.max)) {
      const std::string in = context.empty() ? "" : " of '" + context + "'";
      std::string fix = "choose a multiple that resolves within " + spec.range_str();
      if (spec.max && m > *spec.max) fix += " (at most " + fmt_double(std::floor(*spec.max / resolution)) + "res here)";
      throw InputError("'" + spec.name + "'" + in + " = " + l.str() + " resolves to " + fmt_length_m(m) +
                           " at this cloud's resolution of " + fmt_length_m(resolution) + ", out of range " +
                           spec.range_str(),
                       fix, where);
    }
  }
}

Params ParamTable::with(const std::map<std::string, std::string>& values, const std::string& context) const {
  Params p = defaults();
  for (const auto& [k, v] : values) {
    const ParamSpec& spec = require(k, {}, context);
    if (spec.type == ParamType::List) {
      std::vector<std::string> items;
      std::stringstream ss(v);
      for (std::string item; std::getline(ss, item, ',');)
        if (!trim(item).empty()) items.push_back(trim(item));
      p.set_value(k, items, true);
    } else {
      p.set_value(k, parse_value(spec, v), true);
    }
  }
  return p;
}

// ---- params ----------------------------------------------------------------

const ParamValue& Params::get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end()) throw RuntimeError("plugin asked for undeclared parameter '" + name + "'");
  return it->second;
}

template <class T>
static const T& as(const ParamValue& v, const std::string& name) {
  if (const T* p = std::get_if<T>(&v)) return *p;
  throw RuntimeError("parameter '" + name + "' read with the wrong type");
}

bool Params::boolean(const std::string& n) const { return as<bool>(get(n), n); }
long long Params::integer(const std::string& n) const { return as<long long>(get(n), n); }
double Params::real(const std::string& n) const {
  const ParamValue& v = get(n);
  if (const long long* i = std::get_if<long long>(&v)) return static_cast<double>(*i);
  return as<double>(v, n);
}
Length Params::length(const std::string& n) const { return as<Length>(get(n), n); }
double Params::angle(const std::string& n) const { return as<double>(get(n), n); }
const std::string& Params::str(const std::string& n) const { return as<std::string>(get(n), n); }
const std::vector<std::string>& Params::list(const std::string& n) const {
  return as<std::vector<std::string>>(get(n), n);
}
std::string Params::value_str(const std::string& n) const { return value_to_string(get(n)); }

}  // namespace reglab
