#include "reglab/registry.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <boost/dll/shared_library.hpp>
#include <cstdlib>
#include <dlfcn.h>
#include <filesystem>
#include <sstream>

namespace fs = std::filesystem;

namespace reglab {

namespace {
bool looks_like_library(const fs::path& p) {
  const std::string ext = p.extension().string();
  return ext == ".so" || ext == ".dylib" || ext == ".dll";
}
}  // namespace

Registry Registry::with_default_paths(const std::vector<std::string>& extra) {
  Registry r;
  for (const auto& d : extra) r.add_directory(d);
  if (const char* env = std::getenv("REGLAB_PLUGIN_PATH")) {
    std::stringstream ss(env);
    for (std::string d; std::getline(ss, d, ':');)
      if (!d.empty()) r.add_directory(d);
  }
  // Next to this library: <libdir>/reglab/plugins is both the build tree's plugin
  // folder and the install prefix's, so a moved install keeps working.
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&Registry::with_default_paths), &info) && info.dli_fname)
    r.add_directory((fs::path(info.dli_fname).parent_path() / "reglab" / "plugins").string());
#ifdef REGLAB_INSTALL_PLUGIN_DIR
  r.add_directory(REGLAB_INSTALL_PLUGIN_DIR);
#endif
  return r;
}

Registry::Registry() : mutex_(std::make_unique<std::recursive_mutex>()) {}
Registry::Registry(const Registry& other) : Registry() { *this = other; }
Registry& Registry::operator=(const Registry& other) {
  if (this == &other) return *this;
  if (!mutex_) mutex_ = std::make_unique<std::recursive_mutex>();
  std::scoped_lock lock(*mutex_, *other.mutex_);
  directories_ = other.directories_;
  found_ = other.found_;
  loaded_ = other.loaded_;
  diagnostics_ = other.diagnostics_;
  all_ = other.all_;
  all_loaded_ = other.all_loaded_;
  return *this;
}
Registry::Registry(Registry&&) noexcept = default;
Registry& Registry::operator=(Registry&&) noexcept = default;
Registry::~Registry() = default;

namespace {
// What a library's file name says it holds: libreglab_<kind>_<name>.so (as
// reglab_add_plugin names it), else nothing.
std::pair<std::string, std::string> named_for(const fs::path& file) {
  const std::string stem = file.stem().string();
  const std::string prefix = "libreglab_";
  if (stem.rfind(prefix, 0) != 0) return {};
  for (Kind k : {Kind::Source, Kind::Filter, Kind::Detector, Kind::Descriptor, Kind::Aligner, Kind::Refiner}) {
    const std::string kind = to_string(k);
    if (stem.compare(prefix.size(), kind.size() + 1, kind + "_") == 0 && stem.size() > prefix.size() + kind.size() + 1)
      return {kind, stem.substr(prefix.size() + kind.size() + 1)};
  }
  return {};
}
}  // namespace

void Registry::add_directory(const std::string& dir) {
  std::error_code ec;
  const fs::path canonical = fs::weakly_canonical(dir, ec);
  const std::string key = ec ? dir : canonical.string();
  std::lock_guard lock(*mutex_);
  if (std::find(directories_.begin(), directories_.end(), key) != directories_.end()) return;
  directories_.push_back(key);
  if (!fs::is_directory(key, ec)) {
    spdlog::debug("plugin directory {} does not exist; skipped", key);
    return;
  }
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(key, ec))
    if (e.is_regular_file(ec) && looks_like_library(e.path())) files.push_back(e.path());
  std::sort(files.begin(), files.end());  // deterministic order
  for (const auto& f : files) {
    auto [kind, name] = named_for(f);
    found_.push_back({f.string(), kind, name});
  }
  all_loaded_ = false;
}

bool Registry::add_library(const std::string& file) {
  std::lock_guard lock(*mutex_);
  load_all();  // what was found before it comes first
  auto [kind, name] = named_for(file);
  found_.push_back({file, kind, name});
  all_loaded_ = false;
  return load(found_.size() - 1);
}

bool Registry::load(size_t i) const {
  found_[i].loaded = true;
  const std::string& file = found_[i].file;
  auto skip = [&](const std::string& why) {
    diagnostics_.push_back(file + ": skipped: " + why);
    spdlog::warn("plugin library {} skipped: {}", file, why);
    return false;
  };
  auto lib = std::make_shared<boost::dll::shared_library>();
  try {
    // RTLD_NODELETE: clouds and other data a plugin allocated (their shared_ptr
    // control blocks point into its code) may outlive every plugin object.
    lib->load(file, static_cast<boost::dll::load_mode::type>(RTLD_LAZY | RTLD_LOCAL | RTLD_NODELETE));
  } catch (const std::exception& e) {
    return skip(std::string("cannot be loaded (") + e.what() + ")");
  }
  const char* symbol = BOOST_PP_STRINGIZE(REGLAB_PLUGIN_SYMBOL);
  if (!lib->has(symbol)) return skip(std::string("not a reglab plugin (no '") + symbol + "' symbol)");
  const PluginInfo* info = nullptr;
  try {
    auto& fn = lib->get_alias<PluginInfoFn>(symbol);
    // The key is first; its first int (the ABI number) is read before anything
    // else, the rest of the key only when that number matches.
    const void* raw = &fn();
    const int abi = *static_cast<const int*>(raw);
    if (abi != kAbiVersion)
      return skip("built for plugin ABI " + std::to_string(abi) + ", this reglab uses ABI " +
                  std::to_string(kAbiVersion) + "; rebuild it against this reglab");
    const std::string differs = abi_key_difference(*static_cast<const AbiKey*>(raw), this_build_abi_key());
    if (!differs.empty())
      return skip("built with another ABI key (plugin vs this reglab: " + differs +
                  "); rebuild it against this reglab with the same compiler and libraries");
    info = static_cast<const PluginInfo*>(raw);
  } catch (const std::exception& e) {
    return skip(std::string("its plugin information could not be read (") + e.what() + ")");
  }
  if (info->name.empty() || !info->create) return skip("its plugin information is incomplete");
  const std::string kind = to_string(info->kind);
  if (!found_[i].name.empty() && (found_[i].kind != kind || found_[i].name != info->name))
    diagnostics_.push_back(file + ": named for " + found_[i].kind + " '" + found_[i].name + "' but holds " + kind +
                           " '" + info->name + "'; rename it libreglab_" + kind + "_" + info->name +
                           ".so, or a lookup may pass it by");
  // The first in search order wins, whichever was loaded first.
  for (size_t j = 0; j < found_.size(); ++j) {
    const PluginEntry* prev = found_[j].entry >= 0 ? &loaded_[static_cast<size_t>(found_[j].entry)] : nullptr;
    if (j == i || !prev || prev->info->kind != info->kind || prev->info->name != info->name) continue;
    const std::string& later = j < i ? file : found_[j].file;
    const std::string& first = j < i ? found_[j].file : file;
    diagnostics_.push_back(later + ": " + kind + " '" + info->name + "' already loaded from " + first +
                           "; this copy is ignored");
    spdlog::info("{}: duplicate {} '{}' ignored (first from {})", later, kind, info->name, first);
    if (j < i) return false;
    found_[j].entry = -1;
  }
  loaded_.push_back({info, file, lib});
  found_[i].entry = static_cast<long>(loaded_.size()) - 1;
  return true;
}

void Registry::load_all() const {
  for (size_t i = 0; i < found_.size(); ++i)
    if (!found_[i].loaded) load(i);
  if (all_loaded_) return;
  all_.clear();
  for (const auto& f : found_)
    if (f.entry >= 0) all_.push_back(loaded_[static_cast<size_t>(f.entry)]);
  all_loaded_ = true;
}

const std::vector<PluginEntry>& Registry::entries() const {
  std::lock_guard lock(*mutex_);
  load_all();
  return all_;
}

const std::vector<std::string>& Registry::diagnostics() const {
  std::lock_guard lock(*mutex_);
  load_all();
  return diagnostics_;
}

size_t Registry::loaded_libraries() const {
  std::lock_guard lock(*mutex_);
  return static_cast<size_t>(std::count_if(found_.begin(), found_.end(), [](const Found& f) { return f.loaded; }));
}

std::string abi_key_difference(const AbiKey& plugin, const AbiKey& host) {
  auto compiler = [](const AbiKey& k) {
    const char* name = k.compiler == 1 ? "gcc" : k.compiler == 2 ? "clang" : "another compiler";
    return std::string(name) + " " + std::to_string(k.compiler_major);
  };
  // PCL_VERSION is major * 100000 + minor * 100 + patch (101300: 1.13.0); Eigen's is 30407: 3.4.7
  auto dotted = [](int v, int major_unit) {
    return std::to_string(v / major_unit) + "." + std::to_string(v % major_unit / 100) + "." + std::to_string(v % 100);
  };
  std::vector<std::string> parts;
  auto check = [&](bool same, const std::string& what, const std::string& a, const std::string& b) {
    if (!same) parts.push_back(what + " " + a + " vs " + b);
  };
  check(plugin.version == host.version, "ABI", std::to_string(plugin.version), std::to_string(host.version));
  check(plugin.compiler == host.compiler && plugin.compiler_major == host.compiler_major, "compiler", compiler(plugin),
        compiler(host));
  check(plugin.cxx11_abi == host.cxx11_abi, "_GLIBCXX_USE_CXX11_ABI", std::to_string(plugin.cxx11_abi),
        std::to_string(host.cxx11_abi));
  check(plugin.pcl_version == host.pcl_version, "PCL", dotted(plugin.pcl_version, 100000), dotted(host.pcl_version, 100000));
  check(plugin.eigen_version == host.eigen_version, "Eigen", dotted(plugin.eigen_version, 10000),
        dotted(host.eigen_version, 10000));
  check(plugin.eigen_max_align == host.eigen_max_align, "EIGEN_MAX_STATIC_ALIGN_BYTES",
        std::to_string(plugin.eigen_max_align), std::to_string(host.eigen_max_align));
  char a[16], b[16];
  std::snprintf(a, sizeof a, "%08x", plugin.layout);
  std::snprintf(b, sizeof b, "%08x", host.layout);
  check(plugin.layout == host.layout, "type layout", a, b);
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : "; ") + p;
  return out;
}

const PluginEntry* Registry::find(Kind kind, const std::string& name) const {
  std::lock_guard lock(*mutex_);
  const std::string k = to_string(kind);
  for (size_t i = 0; i < found_.size(); ++i) {
    const Found& f = found_[i];
    if (!f.loaded) {
      if (!f.name.empty() && (f.kind != k || f.name != name)) continue;  // named for another plugin
      load(i);
    }
    if (f.entry < 0) continue;
    const PluginEntry& e = loaded_[static_cast<size_t>(f.entry)];
    if (e.info->kind == kind && e.info->name == name) return &e;
  }
  return nullptr;
}

std::vector<std::string> Registry::names(Kind kind) const {
  std::vector<std::string> n;
  for (const auto& e : entries())
    if (e.info->kind == kind) n.push_back(e.info->name);
  std::sort(n.begin(), n.end());
  return n;
}

const PluginEntry& Registry::require(Kind kind, const std::string& name, const Location& where) const {
  if (const PluginEntry* e = find(kind, name)) return *e;
  const auto known = names(kind);
  std::string list;
  for (const auto& n : known) list += (list.empty() ? "" : ", ") + n;
  const std::string guess = did_you_mean(name, known);
  std::string fix = known.empty() ? std::string("no ") + to_string(kind) +
                                        " plugins were found; check --plugin-path and REGLAB_PLUGIN_PATH"
                                  : "known " + std::string(to_string(kind)) + " plugins: " + list;
  if (!guess.empty()) fix = "did you mean '" + guess + "'? (" + fix + ")";
  throw InputError(std::string("unknown ") + to_string(kind) + " plugin '" + name + "'", fix, where);
}

std::shared_ptr<PluginObject> Registry::create_object(Kind kind, const std::string& name, const Params& params) const {
  const PluginEntry& e = require(kind, name);
  std::unique_ptr<PluginObject> raw = e.info->create(params);
  if (!raw) throw RuntimeError("plugin " + name + " returned no object");
  std::shared_ptr<void> keep = e.handle;
  // The deleter holds the library handle: the code of the object outlives it.
  return std::shared_ptr<PluginObject>(raw.release(), [keep](PluginObject* p) { delete p; });
}

}  // namespace reglab
