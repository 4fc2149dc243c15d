#pragma once
// Finds plugin libraries, checks them and creates plugin objects. Objects keep
// their library loaded for as long as they live.
//
// Libraries are loaded when first needed (issue 20: a command loads only the
// plugins it uses). A folder is listed when it is added; looking up a plugin
// loads, in search order, the libraries that may hold it: those named for it
// (reglab_add_plugin names a library libreglab_<kind>_<name>.so) and those whose
// name says nothing about what they hold. A library named for another plugin is
// not loaded for the lookup, so the first-found rule holds as long as a library
// holds what its name says (entries() reports one that does not). entries(),
// names() and diagnostics() load every library found. Safe to call from several
// threads.
#include <deque>
#include <memory>
#include <mutex>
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
  Registry();
  Registry(const Registry& other);  // copies what was found and loaded so far
  Registry& operator=(const Registry& other);
  Registry(Registry&&) noexcept;
  Registry& operator=(Registry&&) noexcept;
  ~Registry();
  // Scans, in order: `extra` (e.g. --plugin-path), REGLAB_PLUGIN_PATH (colon
  // separated), <folder of libreglab>/reglab/plugins (the build tree or the install
  // prefix), the configured install prefix. The first name wins.
  static Registry with_default_paths(const std::vector<std::string>& extra = {});

  // Adds the plugin libraries in `dir` (not recursive) to the search, to be
  // loaded when needed. A missing directory is a no-op; bad libraries are
  // skipped, when loaded, and recorded in diagnostics().
  void add_directory(const std::string& dir);
  // Loads one library file now (after every library found before it); returns
  // false (and records why) when it is not a plugin.
  bool add_library(const std::string& file);

  // Every plugin found, in search order (loads every library).
  const std::vector<PluginEntry>& entries() const;
  // The first plugin `name` of `kind` in search order, or null (loads only the
  // libraries that may hold it).
  const PluginEntry* find(Kind kind, const std::string& name) const;
  std::vector<std::string> names(Kind kind) const;
  // Skipped libraries and duplicate names, one human-readable line each (loads
  // every library).
  const std::vector<std::string>& diagnostics() const;
  const std::vector<std::string>& directories() const { return directories_; }
  // Libraries loaded so far (what a command has paid for).
  size_t loaded_libraries() const;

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
  struct Found {
    std::string file;
    std::string kind, name;  // what its file name says it holds; empty when it says nothing
    bool loaded = false;
    long entry = -1;  // index in loaded_, when it gave a plugin that counts
  };
  // Loads found_[i] (the lock held); false when it holds no new plugin.
  bool load(size_t i) const;
  void load_all() const;  // the lock held

  std::vector<std::string> directories_;
  mutable std::vector<Found> found_;           // every library file, in search order
  mutable std::deque<PluginEntry> loaded_;     // in load order (push_back keeps addresses)
  mutable std::vector<std::string> diagnostics_;
  mutable std::vector<PluginEntry> all_;       // entries(): set once every library is loaded
  mutable bool all_loaded_ = false;
  mutable std::unique_ptr<std::recursive_mutex> mutex_;
};

}  // namespace reglab
