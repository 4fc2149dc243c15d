#include "test_support.hpp"

#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace reglab::test {

const Registry& registry() {
  static const Registry r = [] {
    Registry reg;
    reg.add_directory(REGLAB_TEST_PLUGIN_DIR);
    return reg;
  }();
  return r;
}

static std::string quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

static std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

CliResult run_cli(const std::vector<std::string>& args) {
  static int counter = 0;
  const std::string dir = temp_dir("cli_io_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
  std::string cmd = quote(REGLAB_CLI_PATH);
  for (const auto& a : args) cmd += " " + quote(a);
  const std::string out = dir + "/out.txt", err = dir + "/err.txt";
  cmd += " >" + quote(out) + " 2>" + quote(err);
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

std::string temp_dir(const std::string& name) {
  const fs::path p = fs::path(REGLAB_BINARY_DIR) / "test_tmp" / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

void write_file(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

std::string data_file(const std::string& relative) {
  const fs::path p = fs::path(REGLAB_SOURCE_DIR) / "data" / relative;
  if (!fs::exists(p)) throw std::runtime_error(p.string() + " is missing: data/ is part of the repository (git checkout data)");
  return p.string();
}

Frame frame_of(Cloud::Ptr cloud, const std::string& id) {
  Frame f;
  f.id = id;
  f.cloud = std::move(cloud);
  return f;
}

Cloud::Ptr floor_and_wall(double shift_y, unsigned seed, bool ridge) {
  auto c = std::make_shared<Cloud>();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  auto add = [&](double x, double y, double z, float nx, float ny, float nz) {
    Point p;
    p.x = static_cast<float>(x), p.y = static_cast<float>(y + shift_y), p.z = static_cast<float>(z);
    p.normal_x = nx, p.normal_y = ny, p.normal_z = nz;
    c->push_back(p);
  };
  for (int i = 0; i < 10000; ++i) {
    const double a = u(rng), y = u(rng);
    if (!ridge || !(a > 0.45 && a < 0.55 && y > 0.5 && y < 0.55)) add(a, y, 0, 0, 0, 1);  // floor, but under the ridge
    add(0, u(rng), u(rng), 1, 0, 0);                                                       // wall
  }
  if (ridge) {
    for (int i = 0; i < 30; ++i) {
      add(0.45 + 0.1 * u(rng), 0.5, 0.03 * u(rng), 0, -1, 0);
      add(0.45 + 0.1 * u(rng), 0.55, 0.03 * u(rng), 0, 1, 0);
    }
    for (int i = 0; i < 50; ++i) add(0.45 + 0.1 * u(rng), 0.5 + 0.05 * u(rng), 0.03, 0, 0, 1);
  }
  c->width = static_cast<uint32_t>(c->size());
  c->height = 1;
  return c;
}

}  // namespace reglab::test
