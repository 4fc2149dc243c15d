// `reglab simulate`: writes simulated Kinect V2 frames and their ground-truth
// poses in a layout that the kinect2 source's replay mode, TUM tools and
// Open3D read back (the kinect2 plugin's `record` parameter does the writing).
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <algorithm>
#include <map>
#include <sstream>

#include "commands.hpp"
#include "options.hpp"
#include "reglab/input_output.hpp"
#include "reglab/errors.hpp"
#include "reglab/registry.hpp"

namespace fs = std::filesystem;

namespace reglab::cli {

namespace {
struct SimulateOptions {
  std::string scene = "room", trajectory = "pan360", poses, output;
  int views = 24;
  long long seed = 1;
  bool no_noise = false;
  std::vector<std::string> set;
};
SimulateOptions simulate_options;

// Bytes one simulated frame takes on disk: the binary PCD of the 512x424
// cloud is a fixed 6.95 MB, the colour and depth PNGs ~0.7 MB with the scene;
// 3 views of the room measured 7.67 MB a frame. Rounded up so the check errs
// on the side of refusing a run that would fill the disk.
constexpr double kBytesPerFrame = 8e6;

// Refuses a run that cannot fit before writing its first frame.
void check_free_space(const std::string& output, size_t frames) {
  std::error_code ec;
  fs::path probe = fs::absolute(output, ec);
  while (!probe.empty() && !fs::exists(probe, ec) && probe != probe.parent_path()) probe = probe.parent_path();
  const fs::space_info space = fs::space(probe, ec);
  if (ec) return;  // no answer (e.g. an exotic file system): the write itself will tell
  const double need = kBytesPerFrame * static_cast<double>(frames);
  if (need > static_cast<double>(space.available)) {
    std::ostringstream msg;
    msg.precision(3);
    msg << frames << " frames need about " << need / 1e9 << " GB, but " << probe.string() << " has "
        << static_cast<double>(space.available) / 1e9 << " GB free";
    throw InputError(msg.str(), "simulate fewer --views, or write to a folder with more free space", {output});
  }
}
}  // namespace

CLI::App* add_simulate_command(CLI::App& app) {
  auto& o = simulate_options;
  auto* sub = app.add_subcommand("simulate", "write simulated Kinect V2 frames (PCD, depth/colour PNG) with TUM and Redwood poses");
  sub->add_option("--scene", o.scene, "'room' (built-in furnished room) or a .ply/.obj mesh")->capture_default_str();
  // the ranges of the kinect2 plugin's `views` and `seed`
  sub->add_option("--views", o.views, "number of views (pan360, path)")
      ->check(integer_in(1, 100000))
      ->capture_default_str();
  sub->add_option("--trajectory", o.trajectory, "pan360, path or poses")->capture_default_str();
  sub->add_option("--poses", o.poses, "poses file for --trajectory poses (TUM, 16 numbers a line, or .log)");
  sub->add_option("--seed", o.seed, "noise seed: the same seed gives the same frames")
      ->check(integer_in(0, 9000000000000000LL))
      ->capture_default_str();
  sub->add_flag("--no-noise", o.no_noise, "exact depth (every noise term off)");
  sub->add_option("--set", o.set, "any kinect2 parameter as KEY=VALUE, e.g. --set tilt=-20deg; lists split at ';': --set 'waypoints=0 0 1.4 0; 1 0 1.4 90' (repeatable)")
      ->type_name("KEY=VALUE");
  sub->add_option("-o,--output", o.output, "output folder")->required();
  return sub;
}

int cmd_simulate(const Global& g) {
  const auto& o = simulate_options;
  std::error_code ec;
  const bool existed = fs::exists(o.output, ec);
  prepare_output_dir(o.output, {"rgb.txt", "depth.txt", "groundtruth.txt", "trajectory.log", "intrinsics.yaml"});
  // before the source exists: creating it lays out the output folder. With
  // --trajectory poses the count is known only once the poses file is read.
  // A refused run leaves nothing behind: not the (empty) folder just made either.
  try {
    if (o.trajectory != "poses") check_free_space(o.output, static_cast<size_t>(std::max(0, o.views)));
  } catch (const InputError&) {
    if (!existed) fs::remove(o.output, ec);
    throw;
  }
  const Registry registry = Registry::with_default_paths(g.plugin_paths);
  const PluginEntry& entry = registry.require(Kind::Source, "kinect2");
  std::map<std::string, std::string> params = {{"mode", "simulate"},
                                               {"scene", o.scene},
                                               {"views", std::to_string(o.views)},
                                               {"trajectory", o.trajectory},
                                               {"seed", std::to_string(o.seed)},
                                               {"record", o.output}};
  if (!o.poses.empty()) params["poses"] = o.poses;
  if (o.no_noise) params["noise"] = "false";
  // list parameters (waypoints, centre) take items separated by ';'
  std::map<std::string, std::vector<std::string>> lists;
  for (const auto& kv : o.set) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError("--set '" + kv + "' is not KEY=VALUE", "write e.g. --set tilt=-20deg");
    const std::string key = kv.substr(0, eq), value = kv.substr(eq + 1);
    const ParamSpec* spec = entry.info->params.find(key);
    if (spec && spec->type == ParamType::List) {
      std::vector<std::string> items;
      std::stringstream ss(value);
      for (std::string item; std::getline(ss, item, ';');)
        if (item.find_first_not_of(' ') != std::string::npos) items.push_back(item);
      lists[key] = items;
    } else {
      params[key] = value;
    }
  }
  Params p = entry.info->params.with(params, "simulate");
  for (const auto& [key, items] : lists) entry.info->params.set_list(p, key, items, {}, "simulate");
  auto source = registry.create<Source>("kinect2", p);
  const size_t n = source->size().value_or(0);
  check_free_space(o.output, n);
  size_t written = 0;
  const bool progress = !g.quiet;
  const bool tty = progress && ::isatty(2) != 0;
  while (auto frame = source->next()) {
    ++written;
    if (tty)
      std::cerr << "\rsimulate: frame " << written << "/" << n << std::flush;
    else if (progress && (written % 10 == 0 || written == n))
      std::cerr << "simulate: frame " << written << "/" << n << "\n";
  }
  if (tty) std::cerr << "\n";
  if (g.quiet) return 0;
  std::cout << "wrote " << written << " frames to " << o.output
            << "/{rgb,depth,cloud}/ with rgb.txt, depth.txt, groundtruth.txt (TUM), trajectory.log (Redwood), "
               "intrinsics.yaml\n";
  return 0;
}

}  // namespace reglab::cli
