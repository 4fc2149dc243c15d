// `reglab check-plugin PATH.so`: loads one plugin library on its own, prints its
// parameter table and runs the plugin contract (reglab/contract.hpp) on it, the
// same checks every in-tree plugin passes. Exit 0 when every check passes, 1 when
// one fails, 2 when the library cannot be loaded as a reglab plugin.
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iomanip>
#include <iostream>

#include "commands.hpp"
#include "reglab/contract.hpp"
#include "reglab/errors.hpp"
#include "reglab/registry.hpp"

namespace reglab::cli {

namespace {
std::string check_plugin_library;
}

CLI::App* add_check_plugin_command(CLI::App& app, Global& g) {
  auto* sub = app.add_subcommand("check-plugin", "run the plugin contract on one plugin library (exit 1 when a check fails)");
  sub->add_option("LIBRARY", check_plugin_library, "the plugin's shared library (libreglab_<kind>_<name>.so)")->required();
  sub->add_flag("--json", g.json, "machine-readable output");
  return sub;
}

int cmd_check_plugin(const Global& g) {
  const std::string& file = check_plugin_library;
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    throw InputError(file + ": no such file", "give the path of a plugin library (.so), e.g. build/plugins/libreglab_filter_x.so");
  Registry registry;
  if (!registry.add_library(file)) {
    const std::string why = registry.diagnostics().empty() ? "it was not loaded" : registry.diagnostics().back();
    throw InputError(why, "build it against this reglab with reglab_add_plugin() (find_package(reglab))");
  }
  const PluginEntry& entry = registry.entries().back();
  const ContractReport report = check_plugin_contract(registry, entry);
  const size_t failed = report.failed();
  if (g.json) {
    nlohmann::json checks = nlohmann::json::array();
    for (const auto& c : report.checks) checks.push_back({{"check", c.name}, {"passed", c.passed}, {"detail", c.detail}});
    std::cout << json_text({{"plugin", report.plugin},
                            {"kind", to_string(report.kind)},
                            {"library", report.library},
                            {"passed", report.checks.size() - failed},
                            {"failed", failed},
                            {"checks", checks}})
              << "\n";
    return failed ? failed_exit(report.plugin + ": " + std::to_string(failed) + " of " +
                                std::to_string(report.checks.size()) + " contract checks failed")
                  : 0;
  }
  print_plugin_table(*entry.info, entry.library);
  std::cout << "\ncontract (reglab " << REGLAB_VERSION << ", plugin ABI " << kAbiVersion << "):\n";
  for (const auto& c : report.checks) {
    std::cout << "  " << (c.passed ? "pass" : "FAIL") << "  " << c.name << "\n";
    if (!c.passed) std::cout << "        " << c.detail << "\n";
  }
  std::cout << "\n" << to_string(report.kind) << " " << report.plugin << ": " << report.checks.size() - failed
            << " passed, " << failed << " failed\n";
  return failed ? failed_exit(report.plugin + ": " + std::to_string(failed) + " of " +
                              std::to_string(report.checks.size()) + " contract checks failed")
                : 0;
}

}  // namespace reglab::cli
