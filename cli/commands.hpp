#pragma once
// The reglab command: each subcommand is a function over parsed options.
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace reglab::cli {

struct Global {
  std::vector<std::string> plugin_paths;
  bool allow_pipeline_plugin_paths = false;
  bool json = false;
  bool quiet = false;  // -q: nothing on stdout/stderr but errors
};

// A JSON document as text; bytes that are not UTF-8 (a pipeline `name:`, a
// path) become U+FFFD instead of aborting the dump after the work is done.
std::string json_text(const nlohmann::json& j, int indent = 2);

// Every command ends a failure (exit 1) the same way: one line on stderr,
// "reglab: failed: <what>", whatever it printed before (run's result, the
// contract's table); bad input is "reglab: error: ..." with a fix (exit 2).
int failed_exit(const std::string& what);

struct PluginsOptions {
  std::string kind, name;
};
int cmd_plugins(const Global& g, const PluginsOptions& o);

int cmd_validate(const Global& g, const std::string& file);

struct RunOptions {
  std::string pipeline, source, target, data, truth, init, output;
  bool output_given = false;  // -o was on the command line (perhaps empty)
  bool strict = false;        // --strict: a weak verdict exits 1
};
// --source/--target files, or --data DATA.yaml (frames from a source plugin,
// ground truth from their poses unless --truth is given). Exit 0 when the
// verdict is ok or weak (weak: a warning on stderr naming the motion; 1 with
// --strict), 1 when it failed.
int cmd_run(const Global& g, const RunOptions& o);

}  // namespace reglab::cli

namespace CLI {
class App;
}
namespace reglab::cli {
// simulate.cpp
CLI::App* add_simulate_command(CLI::App& app);
int cmd_simulate(const Global& g);
// reconstruct.cpp
CLI::App* add_reconstruct_command(CLI::App& app, Global& g);
int cmd_reconstruct(const Global& g);
}  // namespace reglab::cli
namespace reglab::cli {
// study.cpp: `study` and `merge`
std::vector<CLI::App*> add_study_commands(CLI::App& app);
int cmd_study(const Global& g, bool quiet);
int cmd_merge(const Global& g, bool quiet);
}  // namespace reglab::cli
namespace reglab {
struct PluginInfo;
}
namespace reglab::cli {
// commands.cpp: one plugin's header and parameter table (`plugins NAME`, `check-plugin`)
void print_plugin_table(const PluginInfo& info, const std::string& library);
// check_plugin.cpp: `check-plugin LIBRARY`
CLI::App* add_check_plugin_command(CLI::App& app, Global& g);
int cmd_check_plugin(const Global& g);
}  // namespace reglab::cli
