// reglab: command-line entry. Parses arguments and calls core; exit codes:
// 0 success (`run`: verdict ok, or weak without --strict), 1 runtime failure
// (`run`: verdict failed, or weak with --strict), 2 bad input.
#include <pcl/console/print.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <functional>
#include <iostream>

#include "commands.hpp"
#include "huge_pages.hpp"
#include "options.hpp"
#include "reglab/errors.hpp"
#include "reglab/threads.hpp"
#include "reglab/params.hpp"

int main(int argc, char** argv) {
  using namespace reglab::cli;
  CLI::App app{"reglab: coarse-to-dense registration of RGB-D point clouds, plugin-based, YAML-configured"};
  app.set_version_flag("--version", std::string("reglab ") + REGLAB_VERSION);
  app.require_subcommand(1);
  Global g;
  int verbosity = 0;
  bool quiet = false;
  // one directory per --plugin-path: without allow_extra_args(false) a vector
  // option swallows the words after it (`--plugin-path D ransac`)
  app.add_option("--plugin-path", g.plugin_paths, "extra plugin directory, searched first (repeatable)")
      ->type_name("DIR")
      ->allow_extra_args(false);
  int threads = 0;
  app.add_option("--threads", threads, "thread budget of the whole command, split among concurrent work (0 = all cores)")
      ->check(integer_in(0, kMaxThreads))
      ->type_name("N");
  app.add_flag("-v,--verbose", verbosity, "more detail on stderr (-vv for debug)");
  app.add_flag("-q,--quiet", quiet, "only errors on stderr");

  PluginsOptions po;
  auto* plugins = app.add_subcommand("plugins", "list plugins, or print one plugin's parameter table");
  plugins->add_option("--kind", po.kind, "only this kind: source, filter, detector, descriptor, aligner, refiner");
  plugins->add_option("NAME", po.name, "print this plugin's parameters");
  plugins->add_flag("--json", g.json, "machine-readable output");

  std::string validate_file;
  auto* validate = app.add_subcommand("validate", "check a pipeline or study file without running it (exit 2 when invalid)");
  validate->add_option("FILE", validate_file, "pipeline YAML file")->required();
  validate->add_flag("--allow-pipeline-plugin-paths", g.allow_pipeline_plugin_paths,
                     "let the file add plugin directories (loading a library runs its code)");

  RunOptions ro;
  auto* run = app.add_subcommand("run", "register a source cloud onto a target cloud with a pipeline");
  run->footer(
      "Verdict and exit code: ok (exit 0); weak (exit 0, one warning line naming the motion the data hardly "
      "constrain, e.g. a slide along a wall; the JSON carries `verdict` and `weak_motion`; exit 1 with --strict); "
      "failed (exit 1). Bad input exits 2.");
  run->add_option("PIPELINE", ro.pipeline, "pipeline YAML file (default: pipelines/default.yaml, built in)");
  run->add_option("--source", ro.source, "source cloud (.pcd or .ply)");
  run->add_option("--target", ro.target, "target cloud (.pcd or .ply)");
  run->add_option("--data", ro.data, "instead of --source/--target: a YAML data block (source plugin, frame indices)");
  run->add_option("--truth", ro.truth, "ground-truth T_target_source: a text file with a 4x4 matrix, row-major");
  run->add_option("--init", ro.init, "initial T_target_source for a refine-only pipeline (4x4 text file)");
  auto* run_output = run->add_option("-o,--output", ro.output, "write aligned_source.ply, merged.ply and result.json here");
  run->add_flag("--json", g.json, "print the result as one JSON object on stdout");
  run->add_flag("--strict", ro.strict,
                "exit 1 also when the verdict is weak (the result stands, but one named motion is hardly constrained)");
  run->add_flag("--allow-pipeline-plugin-paths", g.allow_pipeline_plugin_paths,
                "let the pipeline add plugin directories (loading a library runs its code)");

  auto* simulate = add_simulate_command(app);
  auto* reconstruct = add_reconstruct_command(app, g);
  const auto study_commands = add_study_commands(app);
  auto* check_plugin = add_check_plugin_command(app, g);

  // global options (-v, --plugin-path, ...) may also follow the subcommand
  for (auto* sub : {plugins, validate, run, simulate, reconstruct, study_commands[0], study_commands[1], check_plugin})
    sub->fallthrough();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own messages get reglab's shape: one error line and a fix
    std::string help = "reglab --help";
    for (const auto* sub : app.get_subcommands()) help = "reglab " + sub->get_name() + " --help";
    if (app.get_subcommands().empty()) {
      // "A subcommand is required" hides the word the user typed: name it
      std::vector<std::string> names;
      const std::function<bool(CLI::App*)> every = [](CLI::App*) { return true; };
      for (const auto* sub : app.get_subcommands(every)) names.push_back(sub->get_name());
      for (int i = 1; i < argc; ++i) {
        const std::string word = argv[i];
        if (word == "--plugin-path") ++i;
        if (word.empty() || word[0] == '-' || word == "--plugin-path") continue;
        const std::string guess = reglab::did_you_mean(word, names);
        std::string all;
        for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
        std::cerr << "reglab: error: unknown command '" << word << "'\n  fix: "
                  << (guess.empty() ? "" : "did you mean '" + guess + "'? ") << "the commands are " << all
                  << " (see `reglab --help`)\n";
        return 2;
      }
    }
    std::cerr << "reglab: error: " << e.what() << "\n  fix: see `" << help << "` for the options and their values\n";
    return 2;
  }
  g.quiet = quiet;
  ro.output_given = run_output->count() > 0;  // `-o ""` is a mistake, not "no outputs"

  auto logger = spdlog::stderr_color_mt("reglab");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("%^[%l]%$ %v");
  spdlog::set_level(quiet ? spdlog::level::err
                          : verbosity >= 2 ? spdlog::level::debug
                          : verbosity == 1 ? spdlog::level::info
                                           : spdlog::level::warn);
  spdlog::debug("heap on transparent huge pages: {}", huge_pages_state());
  reglab::set_process_thread_budget(threads);
  pcl::console::setVerbosityLevel(verbosity >= 2 ? pcl::console::L_DEBUG : pcl::console::L_ALWAYS);

  try {
    check_plugin_paths(g.plugin_paths);
    if (*plugins) return cmd_plugins(g, po);
    if (*validate) return cmd_validate(g, validate_file);
    if (*run) return cmd_run(g, ro);
    if (*simulate) return cmd_simulate(g);
    if (*reconstruct) return cmd_reconstruct(g);
    if (*study_commands[0]) return cmd_study(g, quiet);
    if (*study_commands[1]) return cmd_merge(g, quiet);
    if (*check_plugin) return cmd_check_plugin(g);
  } catch (const reglab::InputError& e) {
    std::cerr << "reglab: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    return reglab::cli::failed_exit(e.what());
  }
  return 2;
}
