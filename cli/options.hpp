#pragma once
// Checks shared by every subcommand's options, so each kind of bad argument
// gets one message wherever it is given.
#include <CLI/CLI.hpp>
#include <string>
#include <vector>

namespace reglab::cli {

// The thread budget of a command: --threads of the whole command and of `reconstruct`.
constexpr long long kMaxThreads = 4096;

// A check for an integer option, run on the text before CLI11 converts it:
// decimal digits only (CLI11 reads 010 as octal, saturates 99999999999999999999
// to the type's maximum and wraps -1 into an unsigned), within [min, max].
CLI::Validator integer_in(long long min, long long max);
// The same check on any text: "" when `text` is such an integer (stored in
// *value when given), else what is wrong with it and the range.
std::string integer_problem(const std::string& text, long long min, long long max, long long* value);

// --plugin-path names folders of plugin libraries: a missing one or a file is
// a typo the registry would otherwise skip without a word. InputError (exit 2).
void check_plugin_paths(const std::vector<std::string>& dirs);

}  // namespace reglab::cli
