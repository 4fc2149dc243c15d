#pragma once
// Finds plugin libraries, checks them and creates plugin objects. Objects keep
// their library loaded for as long as they live.
#include <memory>
#include <string>
#include <vector>

#include "reglab/plugin.hpp"

namespace reglab {

struct PluginEntry {
  const PluginInfo* info = nullptr;
  std::string library;            // file it was loaded from
  std::shared_ptr<void> handle;   // keeps the library loaded
};

class Registry {
 public:
  Registry() = default;
  // Scans, in order: `extra` (e.g. --plugin-path), REGLAB_PLUGIN_PATH (colon
  // separated), <folder of libreglab>/reglab/plugins (the build tree or the install
  // prefix), the configured install prefix. The first name wins.
  static Registry with_default_paths(const std::vector<std::string>& extra = {});

  // Loads every plugin library in `dir` (not recursive). A missing directory is
  // a no-op; bad libraries are skipped and recorded in diagnostics().
  void add_directory(const std::string& dir);
  // Loads one library file; returns false (and records why) when it is not a plugin.
  bool add_library(const std::string& file);

  const std::vector<PluginEntry>& entries() const { return entries_; }
  const PluginEntry* find(Kind kind, const std::string& name) const;
  std::vector<std::string> names(Kind kind) const;
  // Skipped libraries and duplicate names, one human-readable line each.
  const std::vector<std::string>& diagnostics() const { return diagnostics_; }
  const std::vector<std::string>& directories() const { return directories_; }

  // The entry for `name` of `kind`, or InputError listing the known ones.
  const PluginEntry& require(Kind kind, const std::string& name, const Location& where = {}) const;

  template <class Interface>
  std::shared_ptr<Interface> create(const std::string& name, const Params& params) const {
    auto object = std::dynamic_pointer_cast<Interface>(create_object(Interface::kind, name, params));
    if (!object) throw RuntimeError("plugin " + name + " did not create a " + to_string(Interface::kind));
    return object;
  }
  std::shared_ptr<PluginObject> create_object(Kind kind, const std::string& name, const Params& params) const;

 private:
  std::vector<PluginEntry> entries_;
  std::vector<std::string> diagnostics_;
  std::vector<std::string> directories_;
};

}  // namespace reglab
