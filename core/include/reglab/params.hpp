#pragma once
// Typed parameter tables: one table per plugin drives validation, defaults,
// `reglab plugins NAME` and the plugin's README.
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "reglab/errors.hpp"

namespace reglab {

enum class ParamType { Bool, Int, Double, Length, Angle, String, Enum, List };
const char* to_string(ParamType t);

// A length in metres, or in multiples of the measured cloud resolution ("6res").
struct Length {
  double value = 0;
  bool in_resolution = false;
  double metres(double resolution) const { return in_resolution ? value * resolution : value; }
  std::string str() const;
};

using ParamValue = std::variant<bool, long long, double, Length, std::string, std::vector<std::string>>;

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::Double;
  ParamValue default_value;
  std::optional<double> min, max;  // metres for lengths, radians for angles
  std::string unit;                // shown to users: "m", "deg", "", ...
  std::string doc;
  std::vector<std::string> choices;  // for Enum
  std::string default_str() const;
  std::string range_str() const;   // "" when unbounded
};

// Builders for tables that read like the documentation they become.
ParamSpec p_bool(std::string name, bool def, std::string doc);
ParamSpec p_int(std::string name, long long def, std::optional<double> min, std::optional<double> max, std::string doc);
ParamSpec p_double(std::string name, double def, std::optional<double> min, std::optional<double> max, std::string doc,
                   std::string unit = "");
// Length default as text: "3cm", "6res", "0.02".
ParamSpec p_length(std::string name, const std::string& def, std::optional<double> min_m, std::optional<double> max_m,
                   std::string doc);
// Angle default as text: "30deg", "0.5rad"; a bare number is degrees.
ParamSpec p_angle(std::string name, const std::string& def, std::optional<double> min_deg, std::optional<double> max_deg,
                  std::string doc);
ParamSpec p_string(std::string name, std::string def, std::string doc);
ParamSpec p_enum(std::string name, std::string def, std::vector<std::string> choices, std::string doc);
ParamSpec p_list(std::string name, std::vector<std::string> def, std::string doc);

// Parses "0.03", "3cm", "30mm", "0.03m", "6res". Throws InputError naming `where`.
Length parse_length(const std::string& text, const Location& where = {});
// Parses "30deg", "0.5rad", "30" (degrees). Returns radians.
double parse_angle(const std::string& text, const Location& where = {});

// Closest candidate by edit distance, or "" when nothing is close.
std::string did_you_mean(const std::string& word, const std::vector<std::string>& candidates);

class Params;

class ParamTable {
 public:
  ParamTable() = default;
  ParamTable(std::initializer_list<ParamSpec> specs);
  const std::vector<ParamSpec>& specs() const { return specs_; }
  const ParamSpec* find(const std::string& name) const;
  std::vector<std::string> names() const;

  // Defaults for every parameter.
  Params defaults() const;
  // Parses one value given as text (a YAML scalar or a CLI argument) and checks its range.
  ParamValue parse_value(const ParamSpec& spec, const std::string& text, const Location& where = {}) const;
  ParamValue parse_list(const ParamSpec& spec, const std::vector<std::string>& items, const Location& where = {}) const;
  // Defaults overridden by `values`; unknown keys and bad values throw InputError.
  Params with(const std::map<std::string, std::string>& values, const std::string& context = {}) const;
  // Sets one value on `params`, validating it; used by the YAML reader.
  void set(Params& params, const std::string& key, const std::string& text, const Location& where,
           const std::string& context) const;
  void set_list(Params& params, const std::string& key, const std::vector<std::string>& items, const Location& where,
                const std::string& context) const;

 private:
  const ParamSpec& require(const std::string& key, const Location& where, const std::string& context) const;
  std::vector<ParamSpec> specs_;
};

// Resolved parameter values. Accessors throw RuntimeError when a plugin asks for a
// name its table does not declare (a plugin bug, not user input).
class Params {
 public:
  bool has(const std::string& name) const { return values_.count(name) > 0; }
  bool boolean(const std::string& name) const;
  long long integer(const std::string& name) const;
  double real(const std::string& name) const;
  Length length(const std::string& name) const;
  double angle(const std::string& name) const;  // radians
  const std::string& str(const std::string& name) const;
  const std::vector<std::string>& list(const std::string& name) const;
  // true when the user gave the value (not the default)
  bool given(const std::string& name) const { return given_.count(name) > 0; }
  const std::map<std::string, ParamValue>& values() const { return values_; }
  std::string value_str(const std::string& name) const;

  void set_value(const std::string& name, ParamValue v, bool given) {
    values_[name] = std::move(v);
    if (given) given_[name] = true;
  }

 private:
  const ParamValue& get(const std::string& name) const;
  std::map<std::string, ParamValue> values_;
  std::map<std::string, bool> given_;
};

std::string value_to_string(const ParamValue& v);

// Lengths given in "res" can only be range-checked once the resolution is
// known. Throws InputError (at `where`, naming the plugin `context`) when one
// of `params` resolves outside its spec's [min, max] at `resolution`
// (`1e5res` on a 1 cm cloud would otherwise search 1 km radii for minutes).
// Call it wherever a stage's Nres values are resolved, before the stage runs.
// (At parse time a multiple over max / 1 um is already refused for any cloud.)
void check_resolved_lengths(const ParamTable& table, const Params& params, double resolution, const Location& where,
                            const std::string& context);

// A length for people: three significant digits in um, mm, m or km
// ("12.3 mm", "4.2 um"); never "0.000000 m".
std::string fmt_length_m(double metres);

}  // namespace reglab
