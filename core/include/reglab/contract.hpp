#pragma once
// The contract every plugin keeps (DESIGN sections 9-10), as code any plugin
// library can be checked against: `reglab check-plugin PATH.so`, CMake's
// reglab_add_plugin_test(), and tests/contract for the in-tree plugins all run
// check_plugin_contract below. The outcome is one per kind and input, checked
// exactly (not "an error or a result"):
//
// | kind       | empty / all-NaN frame                | three points              | small scene                         |
// |------------|--------------------------------------|---------------------------|-------------------------------------|
// | filter     | InputError                           | 1..n finite points        | 1..n finite points                  |
// | detector   | InputError                           | valid (maybe no) key pts  | >= 1 key point                      |
// | descriptor | no key points: 0 columns, no error;  | shape and finite values   | >= 1 valid, finite descriptor       |
// |            | key points there: InputError         |                           |                                     |
// | aligner    | not converged + reason, T = identity | not converged + reason    | identical frames and descriptors:   |
// |            | (no key points to match)             | (fewer than min_inliers)  | converged, T within 1e-6 of identity|
// | refiner    | InputError                           | not converged + reason,   | onto itself from identity:          |
// |            |                                      | T finite                  | converged, T within 1e-6, fitness 1 |
//
// Every kind: it describes itself (summary; each parameter a doc and a
// default), rejects an unknown key, accepts its defaults, and gives bit-identical
// output with 1 and with 2 threads on the small scene. An InputError must name
// the plugin and carry a fix line; nothing a plugin returns may hold a NaN.
// Sources need data or a device: they are checked to accept their defaults or
// refuse them with an InputError that has a fix; their frames are not read.
#include <string>
#include <vector>

#include "reglab/registry.hpp"

namespace reglab {

struct ContractCheck {
  std::string name;    // what is checked, e.g. "empty frame: InputError naming the plugin, with a fix"
  bool passed = false;
  std::string detail;  // why it failed (or what it measured)
};

struct ContractReport {
  std::string plugin, library;
  Kind kind = Kind::Filter;
  std::vector<ContractCheck> checks;
  size_t failed() const;
};

// Runs the contract on one loaded plugin. Never throws for what the plugin does:
// an exception out of the plugin is a failed check naming it.
ContractReport check_plugin_contract(const Registry& registry, const PluginEntry& entry);

}  // namespace reglab
