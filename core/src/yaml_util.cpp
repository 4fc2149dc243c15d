#include "reglab/yaml_util.hpp"
#include "reglab/input_output.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <unordered_map>
#include <yaml-cpp/eventhandler.h>
#include <yaml-cpp/parser.h>

namespace fs = std::filesystem;

namespace reglab {

namespace {

// `validate scan.pcd` would otherwise end in a YAML syntax error at a byte of
// the point data: say what the file is instead.
void check_yaml_not_data(const std::string& file, const std::string* text) {
  static const std::vector<std::pair<std::string, std::string>> kinds = {
      {".pcd", "a point cloud"}, {".ply", "a point cloud or mesh"}, {".obj", "a mesh"},   {".png", "an image"},
      {".jpg", "an image"},      {".jpeg", "an image"},           {".sqlite", "a study's results store"}};
  std::string ext = fs::path(file).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  const std::string fix = "give a pipeline, data or study .yaml file (clouds go to `reglab run --source/--target`)";
  for (const auto& [e, kind] : kinds)
    if (ext == e) throw InputError("is " + kind + " (" + ext + "), not a YAML file", fix, {file});
  if (text && text->find('\0') != std::string::npos) throw InputError("is a binary file, not a YAML file", fix, {file});
}

}  // namespace

std::string read_text_file(const std::string& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw InputError("no such file", "check the path", {file});
  if (fs::is_directory(file, ec)) throw InputError("is a directory, not a YAML file", "give a .yaml file", {file});
  check_yaml_not_data(file, nullptr);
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
  std::string text = ss.str();
  check_yaml_not_data(file, &text);
  return text;
}

namespace {

// An alias (*name) shares its anchor's node, so parsing stays linear, but every
// walk over the document (the duplicate-key check, reading parameters, hashing a
// study's config) visits the expansion: ten anchors of ten aliases each are 10^10
// nodes. This counts the nodes the aliases add, from the parser's events and
// without expanding anything (an anchored node's expanded size is known when it
// ends), and refuses the document once they pass kMaxAliasNodes. Real files add
// a few hundred; 100000 nodes are walked in milliseconds.
constexpr unsigned long long kMaxAliasNodes = 100000;

class AliasExpansionCounter : public YAML::EventHandler {
 public:
  explicit AliasExpansionCounter(std::string file) : file_(std::move(file)) {}
  void OnDocumentStart(const YAML::Mark&) override {}
  void OnDocumentEnd() override {}
  void OnNull(const YAML::Mark&, YAML::anchor_t anchor) override { leaf(anchor); }
  void OnScalar(const YAML::Mark&, const std::string&, YAML::anchor_t anchor, const std::string&) override {
    leaf(anchor);
  }
  void OnAlias(const YAML::Mark& mark, YAML::anchor_t anchor) override {
    const auto it = sizes_.find(anchor);
    // the anchor is still open: the alias sits inside the node it names
    if (it == sizes_.end())
      throw InputError("an alias refers to a node that contains it (an endless YAML structure)",
                       "replace the alias by the values it stands for", at(mark));
    added_ += it->second;
    if (added_ > kMaxAliasNodes)
      throw InputError("the YAML aliases (*name) expand to more than " + std::to_string(kMaxAliasNodes) +
                           " values (an alias bomb?)",
                       "write the repeated values out, or nest fewer aliases; a pipeline, data or study file "
                       "needs a few hundred values",
                       at(mark));
    add_to_parent(it->second);
  }
  void OnSequenceStart(const YAML::Mark&, const std::string&, YAML::anchor_t anchor,
                       YAML::EmitterStyle::value) override {
    open_.push_back({anchor, 1});
  }
  void OnSequenceEnd() override { close(); }
  void OnMapStart(const YAML::Mark&, const std::string&, YAML::anchor_t anchor, YAML::EmitterStyle::value) override {
    open_.push_back({anchor, 1});
  }
  void OnMapEnd() override { close(); }

 private:
  struct Open {
    YAML::anchor_t anchor;
    unsigned long long size;  // nodes in the expansion so far, this one included
  };
  Location at(const YAML::Mark& m) const { return {file_, m.line + 1, m.column + 1}; }
  void add_to_parent(unsigned long long n) {
    if (!open_.empty()) open_.back().size += n;
  }
  void leaf(YAML::anchor_t anchor) {
    if (anchor) sizes_[anchor] = 1;
    add_to_parent(1);
  }
  void close() {
    const Open o = open_.back();
    open_.pop_back();
    if (o.anchor) sizes_[o.anchor] = o.size;
    add_to_parent(o.size);
  }
  std::string file_;
  std::vector<Open> open_;
  std::unordered_map<YAML::anchor_t, unsigned long long> sizes_;
  unsigned long long added_ = 0;
};

void check_alias_expansion(const std::string& text, const std::string& file) {
  std::istringstream in(text);
  YAML::Parser parser(in);
  AliasExpansionCounter counter(file);
  parser.HandleNextDocument(counter);
}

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
    check_alias_expansion(text, file);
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
