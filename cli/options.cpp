#include "options.hpp"

#include <cerrno>
#include <cstdlib>
#include <filesystem>

#include "reglab/errors.hpp"

namespace fs = std::filesystem;

namespace reglab::cli {

std::string integer_problem(const std::string& text, long long min, long long max, long long* value) {
  const std::string range = "[" + std::to_string(min) + ", " + std::to_string(max) + "]";
  const bool negative = !text.empty() && text[0] == '-';
  const bool integer = text.size() > (negative ? 1u : 0u) &&
                       text.find_first_not_of("0123456789", negative ? 1 : 0) == std::string::npos;
  if (!integer) return "'" + text + "' is not an integer: give one in " + range;
  errno = 0;
  const long long v = std::strtoll(text.c_str(), nullptr, 10);
  if (errno == ERANGE || v < min || v > max) return text + " is out of range: give an integer in " + range;
  if (value) *value = v;
  return {};
}

CLI::Validator integer_in(long long min, long long max) {
  return CLI::Validator([min, max](std::string& text) { return integer_problem(text, min, max, nullptr); },
                        "INT in [" + std::to_string(min) + ", " + std::to_string(max) + "]");
}

void check_plugin_paths(const std::vector<std::string>& dirs) {
  for (const auto& d : dirs) {
    std::error_code ec;
    if (!fs::exists(d, ec))
      throw InputError("--plugin-path: no such folder", "give an existing folder of plugin libraries (.so)", {d});
    if (!fs::is_directory(d, ec))
      throw InputError("--plugin-path: is a file, not a folder",
                       "give the folder that holds the plugin libraries: --plugin-path " +
                           fs::absolute(d, ec).parent_path().string(),
                       {d});
  }
}

}  // namespace reglab::cli
