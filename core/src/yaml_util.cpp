#include "reglab/yaml_util.hpp"
#include "reglab/input_output.hpp"

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace reglab {

std::string read_text_file(const std::string& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw InputError("no such file", "check the path", {file});
  if (fs::is_directory(file, ec)) throw InputError("is a directory, not a YAML file", "give a .yaml file", {file});
  std::ifstream in(file);
  if (!in) throw InputError("cannot be opened", "check its permissions", {file});
  // parsing a huge file takes minutes and gigabytes (yaml-cpp keeps a node per
  // scalar); no pipeline, data or study file comes near the limit
  const auto size = fs::file_size(file, ec);
  if (!ec && size > input_limits().max_yaml_bytes)
    throw InputError("is " + std::to_string(size) + " bytes, over the " + std::to_string(input_limits().max_yaml_bytes) +
                         "-byte limit for a YAML file",
                     "check that this is the right file (raise REGLAB_MAX_YAML_BYTES if it really is one)", {file});
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

namespace {

// yaml-cpp keeps both entries of a repeated key and `map[key]` returns the
// first, so a second `radius:` would be ignored without a word.
void check_duplicate_keys(const YAML::Node& node, const std::string& file, int depth) {
  if (depth > 64)
    throw InputError("the YAML nests deeper than 64 levels", "flatten the file", yaml_location(file, node));
  if (node.IsMap()) {
    std::set<std::string> seen;
    for (auto it = node.begin(); it != node.end(); ++it) {
      if (it->first.IsScalar() && !seen.insert(it->first.Scalar()).second)
        throw InputError("duplicate key '" + it->first.Scalar() + "'",
                         "remove one of the two entries (YAML keeps only one of them)",
                         yaml_location(file, it->first));
      check_duplicate_keys(it->second, file, depth + 1);
    }
  } else if (node.IsSequence()) {
    for (const auto& item : node) check_duplicate_keys(item, file, depth + 1);
  }
}

}  // namespace

YAML::Node parse_yaml(const std::string& text, const std::string& file) {
  if (text.size() > input_limits().max_yaml_bytes)
    throw InputError("the YAML text is " + std::to_string(text.size()) + " bytes, over the " +
                         std::to_string(input_limits().max_yaml_bytes) + "-byte limit",
                     "check that this is the right file (raise REGLAB_MAX_YAML_BYTES if it really is one)", {file});
  try {
    YAML::Node root = YAML::Load(text);
    check_duplicate_keys(root, file, 0);
    return root;
  } catch (const YAML::Exception& e) {
    throw InputError("YAML syntax error: " + e.msg, "fix the YAML syntax at this position (indentation, quotes, colons)",
                     {file, e.mark.line + 1, e.mark.column + 1});
  }
}

Location yaml_location(const std::string& file, const YAML::Node& node) {
  const YAML::Mark m = node.Mark();
  if (m.is_null()) return {file};
  return {file, m.line + 1, m.column + 1};
}

void check_keys(const YAML::Node& map, const std::vector<std::string>& allowed, const std::string& file,
                const std::string& what) {
  for (auto it = map.begin(); it != map.end(); ++it) {
    const std::string key = it->first.Scalar();
    if (std::find(allowed.begin(), allowed.end(), key) != allowed.end()) continue;
    const std::string guess = did_you_mean(key, allowed);
    std::string known;
    for (const auto& a : allowed) known += (known.empty() ? "" : ", ") + a;
    throw InputError("unknown " + what + " key '" + key + "'",
                     guess.empty() ? "known keys: " + known : "did you mean '" + guess + "'? (known keys: " + known + ")",
                     yaml_location(file, it->first));
  }
}

std::string scalar(const YAML::Node& node, const std::string& file, const std::string& key) {
  if (!node.IsScalar())
    throw InputError("`" + key + "` must be a single value", "write `" + key + ": value`", yaml_location(file, node));
  return node.Scalar();
}

std::vector<std::string> string_list(const YAML::Node& node, const std::string& file, const std::string& key) {
  std::vector<std::string> out;
  if (node.IsScalar()) return {node.Scalar()};
  if (!node.IsSequence())
    throw InputError("`" + key + "` must be a list", "write `" + key + ": [a, b]`", yaml_location(file, node));
  for (const auto& item : node) out.push_back(scalar(item, file, key));
  return out;
}

void read_params(const ParamTable& table, const YAML::Node& map, const std::string& file, const std::string& plugin,
                 Params& params) {
  for (auto it = map.begin(); it != map.end(); ++it) {
    const std::string key = it->first.Scalar();
    const YAML::Node value = it->second;
    const Location where = yaml_location(file, value.IsNull() ? it->first : value);
    if (value.IsSequence()) {
      std::vector<std::string> items;
      for (const auto& item : value) items.push_back(scalar(item, file, key));
      table.set_list(params, key, items, yaml_location(file, it->first), plugin);
    } else if (value.IsScalar()) {
      table.set(params, key, value.Scalar(), where, plugin);
    } else if (value.IsNull()) {
      table.set(params, key, "", where, plugin);
    } else {
      // still report an unknown key before complaining about the shape
      if (!table.find(key)) table.set(params, key, "", yaml_location(file, it->first), plugin);
      throw InputError("'" + key + "' of '" + plugin + "' must be a single value, not a map",
                       "write `" + key + ": value`", where);
    }
  }
}

}  // namespace reglab
