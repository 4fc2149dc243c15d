#pragma once
// YAML helpers shared by the pipeline, data and study readers. Every error is an
// InputError with file:line:column.
#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "reglab/params.hpp"

namespace reglab {

std::string read_text_file(const std::string& file);
// Parses YAML text; a syntax error becomes an InputError at its line and column.
YAML::Node parse_yaml(const std::string& text, const std::string& file);
Location yaml_location(const std::string& file, const YAML::Node& node);
// Unknown keys of a map are errors with a did-you-mean.
void check_keys(const YAML::Node& map, const std::vector<std::string>& allowed, const std::string& file,
                const std::string& what);
std::string scalar(const YAML::Node& node, const std::string& file, const std::string& key);
std::vector<std::string> string_list(const YAML::Node& node, const std::string& file, const std::string& key);
// Reads a map of parameters into `params`, validating against `table`.
void read_params(const ParamTable& table, const YAML::Node& map, const std::string& file, const std::string& plugin,
                 Params& params);

}  // namespace reglab
